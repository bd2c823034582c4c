"""The rate-dependent Prandtl-Ishlinskii model (Al Janaideh & Krejčí 2013; Ang et al. 2007) and
its exact compensator.

.. math::

    y(k) = p_0 u(k) + \\sum_i p_i F_{r_i(k)}[u](k) + c,\\qquad
    r_i(k) = r_i + \\beta\\,v(k),\\qquad
    v(k) = a\\,v(k-1) + (1 - a)\\,\\frac{|u(k) - u(k-1)|}{T_s},\\quad
    a = e^{-T_s/\\tau}

(:ref:`theory §16 <theory-16>`): every play threshold widens with the input rate by the same
:math:`\\beta` (s), so loops grow with the frequency. :math:`v` is the rate
:math:`|\\dot u|` (a backward difference) through a first-order low-pass of time constant
:math:`\\tau \\ge 0`; :math:`\\tau = 0` (:math:`a = 0`) is the sampled rate itself. With
:math:`\\kappa = \\beta(1 - a)/T_s` the thresholds at a sample are
:math:`r_i + a\\beta v(k-1) + \\kappa|u(k) - u(k-1)|`: the filtered part is fixed by the state,
so the one-step map below is that of the unfiltered model with :math:`\\kappa` and thresholds
shifted by :math:`a\\beta v(k-1)`.

The one-step map
----------------
Given the state (the plays' outputs :math:`z_i(k-1)`, :math:`u(k-1)` and the widening
:math:`\\beta v(k-1)`), :math:`y(k)` is a
continuous, piecewise linear function of :math:`u(k)`. For a rise (:math:`u(k) > u(k-1)`) a
play dragged by its lower bound :math:`u - r_i(k)` moves with slope :math:`1 - \\kappa` and a
play pushed by its upper bound :math:`u + r_i(k)` (a threshold shrinking after a fast fall)
with slope :math:`1 + \\kappa`; a fall is the mirror image. From the rest state the plays keep
:math:`|(u - z_i) - (u - z_j)| \\le |r_i - r_j|`, so the moving plays are the first
:math:`j` (smallest thresholds), all dragged or all pushed, and the slope of the map is one of

.. math::

    \\kappa p_0 + (1 - \\kappa) P_j,\\qquad (1 + \\kappa) P_j - \\kappa p_0,\\qquad
    P_j = p_0 + \\sum_{i \\le j} p_i,\\quad j = 0..n.

The map is increasing iff all of these are > 0 (:attr:`RatePIModel.is_monotone`). For
:math:`\\kappa = 0` this is the classical condition :math:`P_j > 0`; with weights
:math:`p_i \\ge 0` and :math:`p_0 > 0` it holds for every :math:`\\kappa \\le 1` and fails for
:math:`\\kappa > 1` once some :math:`P_j > \\kappa p_0/(\\kappa - 1)`: a fast rise widens the
thresholds faster than the input moves, the dragged plays fall back and the output can drop
while the input rises. Sampled fast (:math:`T_s < \\beta`) that is the usual case. With
:math:`\\kappa \\ge 1` and every :math:`p_i \\ge 0` the map is still invertible: as
:math:`u(k)` moves away from :math:`u(k-1)` the lower bounds :math:`(1 - \\kappa)u + \\dots`
recede and the upper bounds advance, so plays only let go: a dragged play's
:math:`(1-\\kappa)p_i \\le 0` leaves the slope, which grows to :math:`p_0` (the map is convex
there), or a pushed play's :math:`(1+\\kappa)p_i \\ge 0` leaves a slope that stays
:math:`\\ge p_0`. So a rise reaches every output above :math:`f(u(k-1))` exactly once (it may
dip below first), and a fall every output below it. Either way the compensator finds the
root on the side of :math:`u(k-1)` the desired output lies on, bracketed by steps of
:math:`|y - f(u(k-1))|/p_0` doubled until the output passes it and shrunk by bisection to
adjacent floats (:func:`hystcomp._kernels.models.rate_pi_step`): the model driven by the
compensator's command gives the desired output to round-off. Where the map is not monotone
the command jumps past the dip, and the input that produced an output need not be the one
the compensator returns (a fast fall can raise the output).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._kernels import models as _k
from .._validation import as_float
from ..contract import Kernel
from ..errors import InversionError
from ..model_io import register_model
from ._base import KernelModel, check_unit, lag_pole
from .pi import PIModel

__all__ = ["RatePIModel", "RatePIInverse", "rate_filter"]


def rate_filter(rate_weight: float, rate_time_constant: float,
                sample_time: float) -> tuple[float, float]:
    """``(a, kappa)`` of the kernel: the low-pass coefficient :math:`a = e^{-T_s/\\tau}`
    (0 for :math:`\\tau = 0`) and :math:`\\kappa = \\beta(1 - a)/T_s`, so that the widening is
    :math:`d(k) = a\\,d(k-1) + \\kappa|u(k) - u(k-1)| = \\beta v(k)`.

    Examples
    --------
    >>> rate_filter(2e-3, 0.0, 1e-3)
    (0.0, 2.0)
    """
    a = lag_pole(rate_time_constant, sample_time)
    return a, rate_weight * (1.0 - a) / sample_time


class _RatePI(KernelModel):
    """Parameters, state and invertibility shared by the model and its compensator."""

    _inverse_form = False

    def __init__(self, p0: float, thresholds, weights, rate_weight: float, sample_time: float,
                 offset: float = 0.0, *, rate_time_constant: float = 0.0, input_unit: str = "",
                 output_unit: str = "") -> None:
        name = type(self).__name__
        self.static = PIModel(p0, thresholds, weights, offset)
        self.rate_weight = as_float(rate_weight, "rate_weight", name, low=0.0)
        self.sample_time = as_float(sample_time, "sample_time", name, low=0.0, low_open=True)
        self.rate_time_constant = as_float(rate_time_constant, "rate_time_constant", name,
                                           low=0.0)
        self.input_unit = check_unit(input_unit, "input_unit", name)
        self.output_unit = check_unit(output_unit, "output_unit", name)
        s = self.static
        if self._inverse_form:
            self.check_invertible()
        params = (s.thresholds.copy(), s.weights.copy(), s.p0, self.kappa,
                  self.filter_coefficient, s.offset, self._inverse_form)
        self._kernel = Kernel(_k.rate_pi_step, params, np.zeros(s.n_operators + 2))

    @property
    def n_operators(self) -> int:
        """Number of plays ``n``."""
        return self.static.n_operators

    @property
    def filter_coefficient(self) -> float:
        """:math:`a = e^{-T_s/\\tau}` of the rate's low-pass (0 for :math:`\\tau = 0`)."""
        return rate_filter(self.rate_weight, self.rate_time_constant, self.sample_time)[0]

    @property
    def kappa(self) -> float:
        """:math:`\\kappa = \\beta (1 - a) / T_s`: the threshold growth per unit of input step
        within a sample (:math:`\\beta / T_s` unfiltered)."""
        return rate_filter(self.rate_weight, self.rate_time_constant, self.sample_time)[1]

    @property
    def step_slopes(self) -> np.ndarray:
        """The slopes the one-step map can take (module docstring), shape ``(2, n + 1)``:
        :math:`\\kappa p_0 + (1 - \\kappa) P_j` (plays dragged) and
        :math:`(1 + \\kappa) P_j - \\kappa p_0` (plays pushed back), :math:`j = 0..n`."""
        k, p0 = self.kappa, self.static.p0
        P = self.static.cumulative_slopes
        return np.vstack((k * p0 + (1.0 - k) * P, (1.0 + k) * P - k * p0))

    @property
    def min_step_slope(self) -> float:
        """The smallest of :attr:`step_slopes` (> 0 iff :attr:`is_monotone`)."""
        return float(np.min(self.step_slopes))

    @property
    def is_monotone(self) -> bool:
        """Whether the one-step map is increasing: every :attr:`step_slopes` > 0."""
        return self.min_step_slope > 0

    def check_invertible(self) -> None:
        """Raise :class:`~hystcomp.errors.InversionError` unless p0 > 0 and either the
        one-step map is increasing (:attr:`is_monotone`) or :math:`\\kappa \\ge 1` with every
        weight :math:`p_i \\ge 0` (module docstring); the message names the failing slope."""
        name = type(self).__name__
        p0 = self.static.p0
        if not p0 > 0:
            raise InversionError(f"{name} is not invertible: p0 must be > 0; got p0 = {p0!r}")
        if self.is_monotone or (self.kappa >= 1.0 and np.all(self.static.weights >= 0)):
            return
        slopes = self.step_slopes
        form, j = (int(v) for v in np.argwhere(~(slopes > 0))[0])
        what = ("kappa p0 + (1 - kappa) P_j", "(1 + kappa) P_j - kappa p0")[form]
        raise InversionError(
            f"{name} is not invertible: every slope {what} of its one-step map must be > 0 "
            f"(or kappa >= 1 with every weight >= 0; kappa = rate_weight (1 - a) / sample_time = "
            f"{self.kappa!r}); got {float(slopes[form, j])!r} at j = {j}")

    is_invertible = PIModel.is_invertible

    def _fields(self) -> dict[str, Any]:
        s = self.static
        return {"p0": s.p0, "thresholds": s.thresholds, "weights": s.weights,
                "rate_weight": self.rate_weight, "sample_time": self.sample_time,
                "offset": s.offset, "rate_time_constant": self.rate_time_constant}

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(n_plays={self.n_operators}, "
                f"rate_weight={self.rate_weight:g}, "
                f"rate_time_constant={self.rate_time_constant:g}, "
                f"sample_time={self.sample_time:g})")


@register_model()
class RatePIModel(_RatePI):
    """Rate-dependent Prandtl-Ishlinskii model (Al Janaideh & Krejčí 2013).

    .. math::

        y(k) = p_0 u(k) + \\sum_{i=1}^{n} p_i F_{r_i(k)}[u](k) + c,\\qquad
        r_i(k) = r_i + \\beta\\,v(k),\\qquad
        v(k) = a\\,v(k-1) + (1 - a)\\,\\frac{|u(k) - u(k-1)|}{T_s}

    with :math:`a = e^{-T_s/\\tau}` (:math:`a = 0` for :math:`\\tau = 0`: :math:`v` the
    sampled rate) and the play :math:`F_r[u](k) = \\max(u(k) - r, \\min(u(k) + r, F_r[u](k-1)))`
    (:ref:`theory §16 <theory-16>`).

    Parameters
    ----------
    p0, thresholds, weights, offset :
        As in :class:`PIModel` (:math:`r_i` the thresholds at rest).
    rate_weight : float
        :math:`\\beta \\ge 0`, s: the threshold growth per unit of input rate. 0 gives the
        classical PI (:attr:`static`).
    sample_time : float
        :math:`T_s > 0`, s: the rate is the backward difference at this sample time.
    rate_time_constant : float, default 0
        :math:`\\tau \\ge 0`, s: time constant of the rate's first-order low-pass; 0 takes the
        sampled rate as it is.
    input_unit, output_unit : str

    Notes
    -----
    State ``[z_1 .. z_n, u(k-1), beta v(k-1)]``, zero at rest (the first sample's rate is taken
    from 0). The one-step slopes and invertibility depend on :math:`\\kappa = \\beta(1-a)/T_s`
    only (module docstring).
    Invertible when every slope of the one-step map is > 0, or :math:`\\kappa \\ge 1` with every
    weight :math:`\\ge 0` (:meth:`check_invertible`, module docstring); :meth:`inverse` is the
    exact compensator. Unfiltered (:math:`\\tau = 0`) the thresholds follow the sampled rate with
    no memory: when a fast move stops they narrow at once and the output steps by
    :math:`\\kappa|\\Delta u|` times the dragged plays' weights; filtered, they narrow as
    :math:`a^k` and the output follows smoothly. Kernel:
    :func:`hystcomp._kernels.models.rate_pi_step`.

    References
    ----------
    M. Al Janaideh and P. Krejčí, "Inverse rate-dependent Prandtl-Ishlinskii model for
    feedforward compensation of hysteresis in a piezomicropositioning actuator", IEEE/ASME
    Trans. Mechatronics 18(5), 2013. W. T. Ang, P. K. Khosla and C. N. Riviere, IEEE/ASME
    Trans. Mechatronics 12(2), 2007.

    Examples
    --------
    One play (r = 0.5, weight 1) and p0 = 1 at T_s = 1 with beta = 0.25: u = 1 from rest
    widens the threshold to 0.75, so F = 0.25 and y = 1.25.

    >>> m = RatePIModel(1.0, [0.5], [1.0], rate_weight=0.25, sample_time=1.0)
    >>> m([1.0]).tolist()
    [1.25]
    >>> bool(np.allclose(m.inverse()(m([1.0, 0.2, 0.9])), [1.0, 0.2, 0.9]))
    True
    """

    def inverse(self) -> "RatePIInverse":
        """The exact compensator :class:`RatePIInverse` (units swapped).

        Raises
        ------
        InversionError
            Some slope of the one-step map is <= 0 (the message names it).
        """
        self.check_invertible()
        return RatePIInverse(**self._fields(), input_unit=self.output_unit,
                             output_unit=self.input_unit)

    def inverse_state(self, state=None) -> np.ndarray:
        """State of :meth:`inverse` matching the model state: the same plays and last input
        (the compensator keeps the forward model's state)."""
        return self._checked_state(state, True)


@register_model()
class RatePIInverse(_RatePI):
    """The exact compensator of the :class:`RatePIModel` with these parameters.

    Per sample it returns a :math:`u(k)` with :math:`f(u(k)) = y(k)` to round-off, :math:`f`
    the model's one-step map from its state, on the side of :math:`u(k-1)` the desired output
    lies on (the module docstring: unique there when the model is invertible), by a doubling
    bracket and bisection (:ref:`theory §16 <theory-16>`, the per-sample monotone solve of
    :ref:`§11 <theory-11>`). The model's state is then advanced with :math:`u(k)`. The
    parameters are those of the forward model (units swapped: the input is the desired
    output).

    Raises
    ------
    InversionError
        At construction, when the forward model is not invertible.
    """

    _inverse_form = True

    def inverse(self) -> RatePIModel:
        """The forward model this compensator inverts."""
        return RatePIModel(**self._fields(), input_unit=self.output_unit,
                           output_unit=self.input_unit)

    def inverse_state(self, state=None) -> np.ndarray:
        """State of the forward model matching this compensator's state (the same)."""
        return self._checked_state(state, True)
