"""Open-loop inverse feedforward: u(k) = PI^-1[yd](k) (Zhou et al. 2016, Fig. 4)."""

from __future__ import annotations

import numpy as np

from .._kernels import control as _kc
from .._kernels import operators as _ko
from .._validation import as_signal
from ..models import PIModel, StopPIModel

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

    def __init__(self, inverse_model: PIModel | StopPIModel) -> None:
        if isinstance(inverse_model, StopPIModel):
            self._kind = _kc.FF_STOP
        elif isinstance(inverse_model, PIModel):
            self._kind = _kc.FF_PLAY
        else:
            raise TypeError("inverse_model of InverseFeedforward must be a PIModel or "
                            f"StopPIModel; got {type(inverse_model).__name__}")
        self.inverse_model = inverse_model
        self._thresholds = inverse_model.thresholds
        self._weights = inverse_model.weights
        self._x1 = np.empty(1)
        self._y1 = np.empty(1)
        self.reset()

    def _fresh_state(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.inverse_model
        linear = m.linear_weight if self._kind == _kc.FF_STOP else m.p0
        fp = np.array([linear, m.offset, 0.0])
        return fp, np.zeros(m.n_operators)

    def reset(self) -> None:
        """Return the inverse model to its zero state."""
        self._fp, self._ops = self._fresh_state()

    def step(self, reference_k: float, measurement_k: float = 0.0) -> float:
        """u(k) = PI^-1[yd](k); ``measurement_k`` is ignored (open loop)."""
        return _kc.feedforward_step(reference_k, self._kind, self._thresholds, self._weights,
                                    self._fp, self._ops, self._x1, self._y1)

    def signal(self, reference) -> np.ndarray:
        """The feedforward over a whole reference from the zero state (the streaming state is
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
        return f"InverseFeedforward({self.inverse_model!r})"
