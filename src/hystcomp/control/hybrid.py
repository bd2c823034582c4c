"""Hybrid controller: inverse-model feedforward plus PID feedback (Zhou et al. 2016, Fig. 5)."""

from __future__ import annotations

import numpy as np

from .._kernels import control as _kc
from ..models import PIModel, StopPIModel
from .feedforward import InverseFeedforward
from .pid import PID, check_limits

__all__ = ["HybridController"]


class HybridController:
    """u(k) = sat(PI^-1[yd](k) + u_PID(k)), the hybrid structure of Zhou et al. 2016, Fig. 5.

    .. math:: u(k) = \\mathrm{sat}_{[u_{min}, u_{max}]}\\bigl(\\Gamma^{-1}[y_d](k)
              + u_{PID}(k)\\bigr),\\qquad e(k) = y_d(k) - y(k)

    Parameters
    ----------
    feedforward : InverseFeedforward or PIModel or StopPIModel
        The open-loop part (a model is wrapped in :class:`InverseFeedforward`).
    pid : PID
        Gains, form and anti-windup of the feedback part.
    u_min, u_max : float, optional
        Saturation of the *total* command (the physical input range); default: the PID's limits.
        The PID's own limits are not applied separately; its anti-windup acts on this
        saturation.

    Notes
    -----
    :meth:`step` makes one compiled call (feedforward sum kernel + PID kernel) with
    preallocated buffers and no per-call validation; it equals the compiled closed loop of
    :func:`hystcomp.simulate.simulate` bitwise.
    """

    def __init__(self, feedforward: InverseFeedforward | PIModel | StopPIModel, pid: PID, *,
                 u_min: float | None = None, u_max: float | None = None) -> None:
        if isinstance(feedforward, (PIModel, StopPIModel)):
            feedforward = InverseFeedforward(feedforward)
        if not isinstance(feedforward, InverseFeedforward):
            raise TypeError("feedforward of HybridController must be an InverseFeedforward, "
                            f"PIModel or StopPIModel; got {type(feedforward).__name__}")
        if not isinstance(pid, PID):
            raise TypeError(f"pid of HybridController must be a PID; got {type(pid).__name__}")
        self.feedforward = feedforward
        self.pid = pid
        self.u_min, self.u_max = check_limits(u_min, u_max, "HybridController",
                                              pid.u_min, pid.u_max)
        self._params = pid.params_vector(self.u_min, self.u_max)
        self._pid_state = np.zeros(_kc.PID_NSTATE)

    def with_gains(self, kp: float, ki: float, kd: float) -> "HybridController":
        """The same controller with other PID gains (fresh state, same feedforward model)."""
        ff = self.feedforward
        return HybridController(InverseFeedforward(ff.inverse_model,
                                                   initial_state=ff.initial_state),
                                self.pid.with_gains(kp, ki, kd), u_min=self.u_min,
                                u_max=self.u_max)

    def reset(self) -> None:
        """Reset the feedforward model and the PID state."""
        self.feedforward.reset()
        self._pid_state[:] = 0.0

    @property
    def integral(self) -> float:
        """The PID integral term (positional) or stored PID output (incremental)."""
        return float(self._pid_state[0])

    def step(self, reference_k: float, measurement_k: float) -> float:
        """One sample: returns sat(PI^-1[yd](k) + u_PID(yd(k) - y))."""
        f = self.feedforward
        return _kc.hybrid_step(reference_k, measurement_k, f._kind, f._thresholds, f._weights,
                               f._fp, f._ops, f._x1, f._y1, self._params, self._pid_state)

    def __repr__(self) -> str:
        return (f"HybridController({self.feedforward!r}, {self.pid!r}, u_min={self.u_min:g}, "
                f"u_max={self.u_max:g})")
