"""Open-loop inverse feedforward: u(k) = PI^-1[yd](k) (Zhou et al. 2016, Fig. 4)."""

from __future__ import annotations

import numpy as np

from .._kernels import control as _kc
from .._kernels import operators as _ko
from .._validation import as_signal
from ..models import PIModel, StopPIModel
from ..operators import StopState, as_stop_state

__all__ = ["InverseFeedforward"]


class InverseFeedforward:
    """Inverse-model feedforward controller, the open loop of Zhou et al. 2016, Fig. 4.

    .. math:: u(k) = \\Gamma^{-1}[y_d](k)

    Parameters
    ----------
    inverse_model : PIModel or StopPIModel
        A model that maps the desired output ``yd`` to the actuator input ``u``: an analytical
        inverse (``model.inverse()``) or an inverse identified from data (stop form). It starts
        from its zero state (consistent with a plant at rest in its zero state).

    Notes
    -----
    :meth:`step` ignores the measurement (open loop). It runs the model's own play/stop sum
    kernel on one sample, so a streamed sequence equals :meth:`signal` bitwise.

    Examples
    --------
    >>> plant_model = PIModel(1.0, [0.0, 0.5], [0.5, 0.5])
    >>> ff = InverseFeedforward(plant_model.inverse())
    >>> u = [ff.step(r, 0.0) for r in (0.0, 1.75, 0.25)]
    >>> np.allclose(u, [0.0, 1.0, 0.0])
    True
    """

    def __init__(self, inverse_model: PIModel | StopPIModel, *,
                 initial_state: np.ndarray | StopState | None = None) -> None:
        owner = "InverseFeedforward"
        if isinstance(inverse_model, StopPIModel):
            self._kind = _kc.FF_STOP
            state = as_stop_state(initial_state, inverse_model.n_operators, owner)
        elif isinstance(inverse_model, PIModel):
            self._kind = _kc.FF_PLAY
            state = inverse_model._checked_state(initial_state, True)
        else:
            raise TypeError("inverse_model of InverseFeedforward must be a PIModel or "
                            f"StopPIModel; got {type(inverse_model).__name__}")
        self.inverse_model = inverse_model
        self.initial_state = None if initial_state is None else state
        self._state0 = state
        self._thresholds = inverse_model.thresholds
        self._weights = inverse_model.weights
        self._x1 = np.empty(1)
        self._y1 = np.empty(1)
        self.reset()

    @classmethod
    def from_model(cls, forward_model: PIModel | StopPIModel,
                   state: np.ndarray | StopState | None = None) -> "InverseFeedforward":
        """The exact compensator of ``forward_model`` in the model state ``state``.

        :math:`u(k) = \\Gamma^{-1}[y_d](k)` with the analytical inverse
        ``forward_model.inverse()`` started from ``forward_model.inverse_state(state)``
        (Krejci & Kuhnen 2001; THEORY.md section 3): the inverse state is the one whose output
        brings the model from ``state`` to ``y_d``, so ``forward_model`` driven by ``u`` from
        ``state`` gives ``y_d`` to round-off, also with an offset :math:`c \\ne 0`.
        """
        if not isinstance(forward_model, (PIModel, StopPIModel)):
            raise TypeError("forward_model of InverseFeedforward.from_model must be a PIModel "
                            f"or StopPIModel; got {type(forward_model).__name__}")
        return cls(forward_model.inverse(), initial_state=forward_model.inverse_state(state))

    def _fresh_state(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.inverse_model
        linear = m.linear_weight if self._kind == _kc.FF_STOP else m.p0
        s = self._state0
        if self._kind == _kc.FF_STOP:
            return np.array([linear, m.offset, s.last_input]), s.outputs.copy()
        return np.array([linear, m.offset, 0.0]), s.copy()

    def reset(self) -> None:
        """Return the inverse model to its initial state."""
        self._fp, self._ops = self._fresh_state()

    def step(self, reference_k: float, measurement_k: float = 0.0) -> float:
        """u(k) = PI^-1[yd](k); ``measurement_k`` is ignored (open loop)."""
        return _kc.feedforward_step(reference_k, self._kind, self._thresholds, self._weights,
                                    self._fp, self._ops, self._x1, self._y1)

    def signal(self, reference) -> np.ndarray:
        """The feedforward over a whole reference from the initial state (the streaming state is
        not touched); equals :meth:`reset` followed by :meth:`step` on every sample, bitwise."""
        r = as_signal(reference, "reference", "InverseFeedforward")
        fp, ops = self._fresh_state()
        u = np.empty(r.size)
        if self._kind == _kc.FF_STOP:
            _ko.stop_sum_run(r, fp[2], self._thresholds, self._weights, fp[0], fp[1], ops, u)
        else:
            _ko.play_sum_run(r, self._thresholds, self._weights, fp[0], fp[1], ops, u)
        return u

    def __repr__(self) -> str:
        init = "" if self.initial_state is None else ", initial_state=..."
        return f"InverseFeedforward({self.inverse_model!r}{init})"
