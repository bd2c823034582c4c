"""The compiled contract that models, plants and controllers share.

Every runtime object offers ``kernel()``: a :class:`Kernel`, i.e. a numba ``njit`` step
function, its parameters (a tuple the step never modifies) and its initial state (a flat,
C-contiguous float64 array that the step updates in place; callers copy it before use).

Step signatures
---------------
model       ``step(x, params, state) -> y``     (an inverse is a model too: x = desired output)
plant       ``step(u, params, state) -> y``     (noise-free; measurement noise is the caller's)
controller  ``step(r, y, params, state) -> u``  with ``params = (theta, fixed)``

A controller's ``theta`` is a 1-D float64 array holding its tunable parameters in the order of
``controller.tunable`` (empty for a controller with none); ``fixed`` is anything else the step
needs. Loops over many parameter rows (batched tuning) replace ``theta`` only.

The anchors of this shape are python-control's ``nlsys(updfcn, outfcn, params)`` and scipy's
``lfilter(zi) -> zf``: explicit parameters, explicit state, one step function.

What a controller declares
--------------------------
``tunable``
    Names of the entries of ``theta`` (PID and hybrid: ``("kp", "ki", "kd")``; an inverse
    feedforward: ``()``). ``with_params(theta)`` returns the same controller with other values.
``open_loop``
    True when the command does not depend on the measurement ``y`` (an inverse feedforward).
``sample_time``
    The sample time the controller was designed for, or None when it has none (a
    rate-independent feedforward). The plant owns the sample time; a loop refuses a controller
    made for another one.

Composition
-----------
A composed controller (the hybrid ``sat(ff + PID)``) gets its step from a factory that closes
over its parts' step functions (``hystcomp._kernels.control.feedforward_plus_pid``), so its
``params`` hold only arrays and numbers and the loop never learns what it runs.

Specialisation to a known reference
-----------------------------------
When a loop knows the whole reference in advance (simulation, batched tuning) it asks for
:func:`loop_kernel`. An open-loop controller's command depends on ``r`` only, so it is computed
once (:func:`precompute`: the controller's own kernel stepped over ``r`` in a compiled loop)
and replayed by a playback kernel whose state is the sample counter. A composite offers
``kernel_for_reference(r)`` and specialises its open-loop parts that way (the hybrid replays its
feedforward and runs only the PID per sample and per parameter row). Precomputing steps the
same kernel as streaming, so both give bitwise the same commands.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Kernel", "precompute", "playback", "loop_kernel"]


@dataclass(frozen=True)
class Kernel:
    """A compiled step function with its parameters and initial state.

    Attributes
    ----------
    step : numba dispatcher
        The step function (signature by role, see the module docstring).
    params : tuple
        Numba-compatible values (arrays, floats, nested tuples). No step functions: numba
        would type such a tuple in Python on every call from Python (~100 µs), so composed
        kernels (``HammersteinPlant``, the hybrid controller) close over their parts instead.
    initial_state : ndarray, shape (n_state,)
        Flat float64 state at the start; never modified by the step (callers copy it).
    """

    step: Any
    params: tuple
    initial_state: np.ndarray

    def fresh_state(self) -> np.ndarray:
        """A writable copy of the initial state."""
        return self.initial_state.copy()

    def fast_step(self, n_inputs: int = 1) -> Any:
        """``step`` as a plain compiled callable for calls from Python, with the same
        signature and bitwise the same results: numba's per-call type dispatch (about 1 µs for
        a tuple of arrays) is resolved once here. ``n_inputs`` is 1 for a model or a plant
        (``x``/``u``), 2 for a controller (``r, y``); call it with floats, this ``params`` and
        a float64 state array (unchecked: the real-time fast path).
        """
        from ._kernels import entry_point

        return entry_point(self.step, *([0.0] * n_inputs), self.params, self.fresh_state())


def precompute(kernel: Kernel, reference: np.ndarray) -> np.ndarray:
    """The commands of an open-loop controller kernel over a whole reference.

    ``u[k] = kernel.step(r[k], nan, kernel.params, state)`` from a copy of the initial state,
    in one compiled loop: bitwise what streaming the same controller gives.
    """
    from ._kernels.control import open_loop_run

    r = np.ascontiguousarray(reference, dtype=np.float64)
    u = np.empty(r.size)
    open_loop_run(kernel.step, kernel.params, kernel.fresh_state(), r, u)
    return u


def playback(signal: np.ndarray) -> Kernel:
    """A controller kernel that replays ``signal`` (``params = (empty theta, signal)``;
    state: the sample counter)."""
    from ._kernels.control import playback_step

    return Kernel(playback_step, (np.zeros(0), np.ascontiguousarray(signal, dtype=np.float64)),
                  np.zeros(1))


def loop_kernel(controller: Any, reference: np.ndarray, *, tuned: bool = False) -> Kernel:
    """The kernel a loop runs for ``controller`` over the known ``reference``.

    ``controller.kernel_for_reference(r)`` when the controller offers it; the playback of
    :func:`precompute` for an ``open_loop`` controller; ``controller.kernel()`` otherwise.
    ``tuned=True`` (the loop replaces ``theta`` per parameter row, as batched tuning does):
    an open-loop controller *with* tunable parameters (the inversion-free feedforward's gain)
    runs its own kernel, since a precomputed command holds one ``theta`` only.
    """
    if tuned and getattr(controller, "open_loop", False) and tuple(
            getattr(controller, "tunable", ())):
        return controller.kernel()
    special = getattr(controller, "kernel_for_reference", None)
    if special is not None:
        return special(reference)
    if getattr(controller, "open_loop", False):
        return playback(precompute(controller.kernel(), reference))
    return controller.kernel()
