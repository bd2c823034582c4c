"""Compiled numba kernels: plain float64 loops with explicit state and no validation.

This package is the only place that imports numba. Public wrappers validate their arguments and
call these kernels; a streaming ``step`` calls the same ``*_run`` kernel as the batch path with a
one-sample input, so streaming, batch and chunked evaluation are bitwise identical.

Composed kernels (a controller around a model's step, a loop around a plant's and a
controller's step) close over their component steps and are generated as modules that numba
caches on disk (:mod:`hystcomp._kernels.compose`); no kernel takes a step function as an
argument.
"""


def entry_point(step, *example_args):
    """The compiled entry point of the njit function ``step`` for the types of
    ``example_args``: a plain builtin callable that skips numba's per-call type dispatch.

    Calling a dispatcher from Python types every argument first; for a tuple of arrays that
    costs more than a 2000-operator step itself. The entry point of the already selected
    overload unboxes the arguments directly, so a streaming ``step`` from Python pays for
    the arithmetic and the unboxing only. It runs the same machine code as the dispatcher
    (bitwise the same results), and must be called with arguments of the example types.
    A ``step`` that is not a numba dispatcher is returned unchanged.
    """
    typeof = getattr(step, "typeof_pyval", None)
    if typeof is None:
        return step
    types = tuple(typeof(a) for a in example_args)
    step.compile(types)
    return step.overloads[types].entry_point
