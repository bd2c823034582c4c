"""C emitters of the model families with an explicit evaluation: PI (play form) and stop-form PI.

Each emitter writes the model's own kernel loop (:func:`hystcomp._kernels.operators.play_sum_run`,
:func:`~hystcomp._kernels.operators.stop_sum_run`) for one sample, with the same operator
formula; only the order of the weighted sum may differ from the compiled Python (which
vectorises it), so the double build agrees to round-off of that sum.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_state_vector
from ..models import PIModel, StopPIModel
from ..operators import as_stop_state
from .c import CArray, CContext, FamilyCode, Operations, StateField, register_c_family

_SUM = """\
$real acc = 0;
int i;
for (i = 0; i < {n}; ++i) {{
    const $real o = {operator};
    s->{field}[i] = o;
    acc += ${{P}}weights[i] * o;
}}
ff = {linear} * x + acc + {offset};"""


def _superposition(model, linear: float, ctx: CContext, kind: str, field: str, operator: str,
                   state,
                   extra_state: tuple[StateField, ...], prologue: str,
                   epilogue: str, extra_ops: Operations, equation: str) -> FamilyCode:
    """linear*x + sum_i w_i O_i + offset over a bank of ``n`` operators of one kind."""
    n = model.n_operators
    body = _SUM.format(n=n, operator=operator, field=field,
                       linear=ctx.literal(linear), offset=ctx.literal(model.offset))
    arrays = (CArray("thresholds", model.thresholds, f"{kind} thresholds r_i"),
              CArray("weights", model.weights, f"{kind} weights"))
    ops = Operations(add=2 * n + 2, mul=n + 1, compare=2 * n) + extra_ops
    return FamilyCode(equation, arrays,
                      (StateField(field, n, state, f"{kind} operator outputs at k-1"),)
                      + extra_state, prologue + body + epilogue, ops)


def emit_pi(model: PIModel, initial_state, ctx: CContext) -> FamilyCode:
    """Play form: u = p0 x + sum_i p_i F_{r_i}[x] + c, F_r[x] = max(x - r, min(x + r, z))."""
    z0 = as_state_vector(initial_state, model.n_operators, "initial_state", "to_c")
    return _superposition(
        model, model.p0, ctx, "play", "play",
        "${P}max(x - ${P}thresholds[i], ${P}min(x + ${P}thresholds[i], s->play[i]))", z0, (),
        "", "", Operations(add=model.n_operators),
        f"PIModel (play form), u = p0 x + sum_i p_i F_r_i[x] + c, {model.n_operators} "
        f"operators, p0 = {model.p0!r}, c = {model.offset!r}")


def emit_stop_pi(model: StopPIModel, initial_state, ctx: CContext) -> FamilyCode:
    """Stop form: u = a x + sum_i b_i E_{r_i}[x] + c, E_r = min(r, max(-r, x - x_prev + e))."""
    s0 = as_stop_state(initial_state, model.n_operators, "to_c")
    last = StateField("stop_last_input", 1, np.array([s0.last_input]), "input x(k-1)")
    return _superposition(
        model, model.linear_weight, ctx, "stop", "stop",
        "${P}min(${P}thresholds[i], ${P}max(-${P}thresholds[i], dx + s->stop[i]))",
        s0.outputs, (last,), "const $real dx = x - s->stop_last_input;\n",
        "\ns->stop_last_input = x;", Operations(add=1),
        f"StopPIModel (stop form), u = a x + sum_i b_i E_r_i[x] + c, {model.n_operators} "
        f"operators, a = {model.linear_weight!r}, c = {model.offset!r}")


register_c_family(PIModel, emit_pi)
register_c_family(StopPIModel, emit_stop_pi)
