"""C emitters of the model families with an explicit evaluation: PI (play form) and stop-form PI.

Each emitter writes the model's kernel (:func:`hystcomp._kernels.operators.play_sum_run`,
:func:`~hystcomp._kernels.operators.stop_sum_run`) for one sample with the same operator
formula, so the operator states are bitwise those of Python. The weighted sum runs in
interleaved partial sums (:data:`LANES`: independent chains that a compiler can pipeline or
vectorise under strict IEEE semantics); the compiled Python sum is vectorised in its own order,
so the double build agrees with it to round-off of that sum.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .._validation import as_state_vector
from ..models import PIModel, StopPIModel
from ..operators import as_stop_state
from .c import CArray, CContext, FamilyCode, Operations, StateField, register_c_family

_SUM = """\
$real acc[{lanes}] = {{{zeros}}};
long i, j; /* long: at least 32 bits, also on 16-bit targets */
for (i = 0; i + {lanes} <= {n}; i += {lanes}) {{
    for (j = 0; j < {lanes}; ++j) {{
        const $real o = ${{P}}{kind}({arg}, ${{P}}thresholds[i + j], s->{kind}[i + j]);
        s->{kind}[i + j] = o;
        acc[j] += ${{P}}weights[i + j] * o;
    }}
}}
for (; i < {n}; ++i) {{
    const $real o = ${{P}}{kind}({arg}, ${{P}}thresholds[i], s->{kind}[i]);
    s->{kind}[i] = o;
    acc[0] += ${{P}}weights[i] * o;
}}
ff = {linear} * x + {total} + {offset};"""
# partial sums per precision: two 16-byte vectors' worth of double, one of float (the fastest
# at -O2 and -O3 with gcc 12 in benchmarks/export.py; on a scalar FPU they only pipeline)
LANES = {"double": 8, "float": 4}


def _pairwise(terms: list[str]) -> str:
    """``((a + b) + (c + d))``: the partial sums joined as a balanced tree."""
    while len(terms) > 1:
        terms = [f"({terms[i]} + {terms[i + 1]})" for i in range(0, len(terms), 2)]
    return terms[0]


def operator_sum(model, linear: float, ctx: CContext, kind: str, arg: str, operator: str,
                 state: np.ndarray) -> FamilyCode:
    """``ff = linear*x + sum_i w_i O_i + offset`` over ``n`` operators ``O`` of one kind.

    ``operator`` is the C expression of one operator output in ``v`` (the value ``arg``
    passed in: ``x`` or ``dx``), ``r`` and ``prev`` (its previous output); it becomes the
    function ``<name>_<kind>``. The state member ``<kind>`` holds the outputs.
    """
    n = model.n_operators
    lanes = LANES[ctx.precision]
    body = _SUM.format(n=n, kind=kind, arg=arg, linear=ctx.literal(linear),
                       offset=ctx.literal(model.offset), lanes=lanes,
                       zeros=", ".join(["0"] * lanes),
                       total=_pairwise([f"acc[{j}]" for j in range(lanes)]))
    function = (f"static $real ${{P}}{kind}($real v, $real r, $real prev) "
                f"{{ return {operator}; }}")
    return FamilyCode(
        equation="",
        arrays=(CArray("thresholds", model.thresholds, f"{kind} thresholds r_i"),
                CArray("weights", model.weights, f"{kind} weights")),
        state=(StateField(kind, n, state, f"{kind} operator outputs at k-1"),),
        functions=function, body=body,
        # per operator: 2 compares, 1 mul, 1 add into acc; lanes - 1 adds joining the partial
        # sums; linear * x, + sum, + offset
        operations=Operations(add=n + lanes + 1, mul=n + 1, compare=2 * n))


def emit_pi(model: PIModel, initial_state, ctx: CContext) -> FamilyCode:
    """Play form: u = p0 x + sum_i p_i F_{r_i}[x] + c, F_r[x] = max(x - r, min(x + r, z))."""
    n = model.n_operators
    z0 = as_state_vector(initial_state, n, "initial_state", "to_c")
    code = operator_sum(model, model.p0, ctx, "play", "x",
                        "${P}max(v - r, ${P}min(v + r, prev))", z0)
    return replace(code, equation=f"PIModel (play form), u = p0 x + sum_i p_i F_r_i[x] + c, "
                                  f"{n} operators, p0 = {model.p0!r}, c = {model.offset!r}",
                   operations=code.operations + Operations(add=2 * n))  # v - r, v + r


def emit_stop_pi(model: StopPIModel, initial_state, ctx: CContext) -> FamilyCode:
    """Stop form: u = a x + sum_i b_i E_{r_i}[x] + c, E_r = min(r, max(-r, x - x_prev + e))."""
    n = model.n_operators
    s0 = as_stop_state(initial_state, n, "to_c")
    code = operator_sum(model, model.linear_weight, ctx, "stop", "dx",
                        "${P}min(r, ${P}max(-r, v + prev))", s0.outputs)
    last = StateField("stop_last_input", None, np.array([s0.last_input]), "input x(k-1)")
    return replace(code, equation=f"StopPIModel (stop form), u = a x + sum_i b_i E_r_i[x] + c, "
                                  f"{n} operators, a = {model.linear_weight!r}, "
                                  f"c = {model.offset!r}",
                   state=code.state + (last,),
                   body=("const $real dx = x - s->stop_last_input;\n" + code.body
                         + "\ns->stop_last_input = x;"),
                   operations=code.operations + Operations(add=n + 1))  # dx; v + prev


register_c_family(PIModel, emit_pi)
register_c_family(StopPIModel, emit_stop_pi)
