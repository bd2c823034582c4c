"""The hysteretic oscillators: a mass-spring-damper whose restoring force is an odd polynomial
of a Prandtl-Ishlinskii operator of the displacement (the feedback structure of
:ref:`theory §17 <theory-17>`, the output map of :ref:`§18 <theory-18>`), or a Duhem operator
of it (:class:`DuhemOscillatorModel`, its own equations there), and their model-based
feedforward.

.. math::

    m\\ddot y + c\\dot y + H[y] = u,\\qquad H[y] = g(w),\\quad
    w = k y + \\sum_{i=1}^{n} p_i F_{r_i}[y],\\quad g(w) = w + \\sum_{j} a_{2j+1} w^{2j+1}

with :math:`F_{r_i}` the play operators (:ref:`theory §1 <theory-1>`); without coefficients g is
the identity and H the PI force :math:`k y + \\sum_i p_i F_{r_i}[y]`. Right after a reversal
every play is held and the slope of H is :math:`g'(w_\\text{rev})\\,k`: it grows with the force
at the reversal for positive coefficients, as the Bouc-Wen force's does, where the PI force's
slope is always k. The model runs at a
sample time :math:`T_s`: the input is linear between its samples, and ``substeps`` classical
RK4 steps of :math:`T_s/\\text{substeps}` integrate :math:`(y, \\dot y)` over each sample (the
plays taken from their committed states at every stage, committed at the end of each step);
the output at sample k is :math:`y(kT_s)`, so the model is causal with a direct path from
the interpolated input. Every state is zero at rest, an equilibrium at :math:`u = 0`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._kernels import models as _k
from .._kernels.plants import simulate_kernel
from .._validation import as_float, as_int, as_signal, as_vector
from ..contract import Kernel
from ..errors import ValidationError
from ..model_io import register_model
from ._base import KernelModel, check_unit, frozen
from .pi import PIModel

__all__ = ["HystereticOscillatorModel", "DuhemOscillatorModel", "MAX_COEFFICIENTS",
           "MAX_KNOTS"]

#: Most odd coefficients :math:`a_3, a_5, \\dots` of the output map g (degree 7).
MAX_COEFFICIENTS = 3
#: Most knots of each slope function of :class:`DuhemOscillatorModel`.
MAX_KNOTS = 64


def _rising_output_map(coefficients: np.ndarray) -> bool:
    """Whether :math:`g(w) = w + \\sum_j a_{2j+1} w^{2j+1}` rises strictly on the whole line:
    :math:`g'(w) = q(w^2)`, :math:`q(s) = 1 + \\sum_j (2j+1) a_{2j+1} s^j`, with q(0) = 1 and
    no real root :math:`s \\ge 0` (a negative leading coefficient always gives one)."""
    q = np.trim_zeros(np.concatenate(([1.0], coefficients * np.arange(3, 2 * coefficients.size
                                                                         + 2, 2))), "b")
    if q.size == 1:
        return True
    roots = np.polynomial.polynomial.polyroots(q)
    real = np.abs(roots.imag) <= 1e-9 * (1.0 + np.abs(roots.real))
    return not np.any(real & (roots.real >= 0.0))


def _output_map_coefficients(coefficients: np.ndarray) -> np.ndarray:
    """The kernel's :math:`a_1..a_d` of g (:func:`hystcomp._kernels.models.polynomial`):
    ``[1, 0, a_3, 0, a_5, ...]``, ``[1]`` for the identity."""
    a = np.zeros(1 + 2 * coefficients.size)
    a[0] = 1.0
    a[2::2] = coefficients
    return a


def _output_map(w: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """:math:`g(w)` of the odd ``coefficients`` :math:`a_3, a_5, \\dots` along ``w``."""
    return np.polynomial.polynomial.polyval(
        w, np.concatenate(([0.0], _output_map_coefficients(coefficients))))


def _slope_knots(values, name: str, owner: str) -> np.ndarray:
    """Knot values of a Duhem slope function: 2 to :data:`MAX_KNOTS`, each positive."""
    a = as_vector(values, name, owner)
    if not 2 <= a.size <= MAX_KNOTS:
        raise ValidationError(f"{name} of {owner} must have 2 to {MAX_KNOTS} knot values; "
                              f"got {a.size}")
    if not np.min(a) > 0:
        j = int(np.argmin(a))
        raise ValidationError(f"{name} of {owner} must be positive at every knot (z rises "
                              f"with y on every branch); got {float(a[j])!r} at knot {j + 1}")
    return a


class _InverseDynamics:
    """The oscillators' small-signal frequency and model-based feedforward, from ``mass``,
    ``damping``, ``stiffness``, ``sample_time`` and ``restoring_force``."""

    mass: float
    damping: float
    stiffness: float
    sample_time: float

    @property
    def natural_frequency(self) -> float:
        """Small-amplitude natural frequency :math:`\\sqrt{k/m}/2\\pi`, Hz (hysteresis held)."""
        return float(np.sqrt(self.stiffness / self.mass) / (2.0 * np.pi))

    def feedforward(self, reference) -> np.ndarray:
        """The force that makes the model follow a smooth reference: the inverse dynamics

        .. math:: u(k) = m\\,\\ddot y_d(k) + c\\,\\dot y_d(k) + H[y_d](k)

        (:ref:`theory §17 <theory-17>`), :math:`H` the model's ``restoring_force``, with the
        derivatives by second-order central differences at :math:`T_s` (one-sided at the
        ends) and the hysteresis run from rest over :math:`y_d`. The inverse of a
        second-order system differentiates twice, so the reference must be smooth: twice
        differentiable, starting at rest (:math:`y_d`, :math:`\\dot y_d` zero at the start)
        and band-limited well below the Nyquist frequency; pass it through a low-pass filter
        of at least second order (e.g. a critically damped one) first when it is not. The
        error of the differences is :math:`O((\\omega T_s)^2)` relative at frequency
        :math:`\\omega`, and the model's linear input interpolation adds one of the same
        order.

        Parameters
        ----------
        reference : array_like, shape (N,), N >= 3
            :math:`y_d` at the model's sample time, output unit.

        Returns
        -------
        ndarray, shape (N,)
            The command, input unit, for :meth:`run` from rest.
        """
        yd = as_signal(reference, "reference", f"{type(self).__name__}.feedforward")
        if yd.size < 3:
            raise ValidationError(f"reference of {type(self).__name__}.feedforward must have "
                                  f"at least 3 samples (two derivatives); got {yd.size}")
        v = np.gradient(yd, self.sample_time, edge_order=2)
        a = np.gradient(v, self.sample_time, edge_order=2)
        return self.mass * a + self.damping * v + self.restoring_force(yd)


@register_model()
class HystereticOscillatorModel(_InverseDynamics, KernelModel):
    """Mass-spring-damper with a hysteretic restoring force, driven by a force.

    .. math::

        m\\ddot y + c\\dot y + g\\Bigl(k y + \\sum_{i=1}^{n} p_i F_{r_i}[y]\\Bigr) = u,\\qquad
        g(w) = w + \\sum_{j=1}^{d} a_{2j+1} w^{2j+1}

    (:ref:`theory §17 <theory-17>`; module docstring for the discretisation and the slope
    after a reversal).

    Parameters
    ----------
    mass, damping, stiffness : float
        :math:`m > 0`, :math:`c > 0`, :math:`k > 0` (input unit per output unit times
        s^2, s and 1): the linear part is then stable. The stiffness right after every
        reversal (all plays held) is :math:`g'(w)\\,k`, k without coefficients.
    thresholds : array_like, shape (n,)
        Play thresholds :math:`r_i \\ge 0` (output unit), strictly increasing; empty (with
        empty ``weights``) for the linear oscillator.
    weights : array_like, shape (n,)
        :math:`p_i`, of either sign, with every cumulative stiffness
        :math:`k + p_1 + \\dots + p_j > 0` (the restoring force increases with y on every
        branch: a passive spring).
    coefficients : array_like, shape (d,), default ()
        :math:`a_3, a_5, \\dots, a_{2d+1}` of g (input unit to the power -2, -4, ...),
        :math:`0 \\le d \\le` :data:`MAX_COEFFICIENTS`, of either sign with g rising strictly
        on the whole line (:math:`g' > 0`: H then rises on every branch); empty: g is the
        identity (the PI force).
    sample_time : float
        :math:`T_s > 0`, s.
    substeps : int, default 4
        RK4 steps per sample (1 to 64).
    input_unit, output_unit : str

    Notes
    -----
    State ``[y, y', u(k-1), z_1 .. z_n]``, zero at rest. Kernel:
    :func:`hystcomp._kernels.models.hysteretic_oscillator_step`, serving ``step`` and batch
    runs alike. There is no inverse model in the compiled contract: :meth:`feedforward`
    inverts the dynamics on a smooth reference.

    Examples
    --------
    Overdamped, a step drags the play all the way: :math:`k y + p(y - r) = 1` at rest.

    >>> m = HystereticOscillatorModel(1.0, 40.0, 100.0, [0.01], [50.0], sample_time=1e-3)
    >>> round(float(m(np.full(10000, 1.0))[-1]), 9)
    0.01

    With :math:`g(w) = w + 4 w^3`, :math:`g(w) = 34` at :math:`w = 2 = 100 y + 50 (y - 0.01)`:

    >>> m = HystereticOscillatorModel(1.0, 400.0, 100.0, [0.01], [50.0], sample_time=1e-3,
    ...                               coefficients=[4.0])
    >>> round(float(m(np.full(10000, 34.0))[-1]) * 60, 9)
    1.0
    """

    def __init__(self, mass: float, damping: float, stiffness: float, thresholds, weights,
                 sample_time: float, substeps: int = 4, *, coefficients=(),
                 input_unit: str = "", output_unit: str = "") -> None:
        name = type(self).__name__
        self.mass = as_float(mass, "mass", name, low=0.0, low_open=True)
        self.damping = as_float(damping, "damping", name, low=0.0, low_open=True)
        self.stiffness = as_float(stiffness, "stiffness", name, low=0.0, low_open=True)
        empty = np.size(thresholds) == 0 and np.size(weights) == 0
        self.play = None if empty else PIModel(0.0, thresholds, weights)
        self.sample_time = as_float(sample_time, "sample_time", name, low=0.0, low_open=True)
        if isinstance(substeps, float) and substeps.is_integer():
            substeps = int(substeps)   # a model file's numbers are read as floats
        self.substeps = as_int(substeps, "substeps", name, low=1, high=64)
        self.input_unit = check_unit(input_unit, "input_unit", name)
        self.output_unit = check_unit(output_unit, "output_unit", name)
        cumulative = self.stiffness + np.cumsum(self.weights)
        if cumulative.size and not np.min(cumulative) > 0:
            j = int(np.argmin(cumulative))
            raise ValidationError(f"weights of {name} must keep every cumulative stiffness "
                                  f"k + p_1 + ... + p_j positive (a passive spring); got "
                                  f"{float(cumulative[j])!r} at j = {j + 1}")
        a = as_vector(coefficients, "coefficients", name, allow_empty=True)
        if a.size > MAX_COEFFICIENTS:
            raise ValidationError(f"coefficients of {name} must be a_3..a_(2d+1) with d <= "
                                  f"{MAX_COEFFICIENTS}; got d = {a.size}")
        if not _rising_output_map(a):
            raise ValidationError(f"coefficients of {name} must make g(w) = w + a_3 w^3 + ... "
                                  f"rise strictly on the whole line (g' > 0, a passive "
                                  f"spring); got {a.tolist()!r}")
        self.coefficients = frozen(a)
        params = (self.mass, self.damping, self.stiffness, self.thresholds.copy(),
                  self.weights.copy(), _output_map_coefficients(a), self.substeps,
                  self.sample_time)
        self._kernel = Kernel(_k.hysteretic_oscillator_step, params,
                              np.zeros(3 + self.n_operators))

    @property
    def thresholds(self) -> np.ndarray:
        """The play thresholds :math:`r_i` (empty: the linear oscillator)."""
        return np.zeros(0) if self.play is None else self.play.thresholds

    @property
    def weights(self) -> np.ndarray:
        """The play weights :math:`p_i`."""
        return np.zeros(0) if self.play is None else self.play.weights

    @property
    def n_operators(self) -> int:
        """Number of plays ``n`` of the restoring force (0: the linear oscillator)."""
        return int(self.thresholds.size)

    def restoring_force(self, y) -> np.ndarray:
        """:math:`H[y] = g(k y + \\sum_i p_i F_{r_i}[y])` along a displacement ``y``, the plays
        run from rest (output unit in, input unit out)."""
        ys = as_signal(y, "y", f"{type(self).__name__}.restoring_force")
        w = self.stiffness * ys if self.play is None else self.stiffness * ys + self.play(ys)
        return _output_map(w, self.coefficients)

    def _fields(self) -> dict[str, Any]:
        return {"mass": self.mass, "damping": self.damping, "stiffness": self.stiffness,
                "thresholds": self.thresholds, "weights": self.weights,
                "sample_time": self.sample_time, "substeps": self.substeps,
                "coefficients": self.coefficients}

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(mass={self.mass:.6g}, damping={self.damping:.6g}, "
                f"stiffness={self.stiffness:.6g}, n_plays={self.n_operators}, "
                f"degree={2 * self.coefficients.size + 1}, "
                f"sample_time={self.sample_time:g})")


@register_model()
class DuhemOscillatorModel(_InverseDynamics, KernelModel):
    """Mass-spring-damper whose hysteretic restoring force is a Duhem operator of the
    displacement, driven by a force.

    .. math::

        m\\ddot y + c\\dot y + k y + z = u,\\qquad \\dot z = f_s(z)\\,\\dot y,\\quad
        s = \\operatorname{sign}\\dot y,\\qquad f_\\pm(z) = \\sum_{j=1}^{n} a^\\pm_j\\,\\phi_j(z)

    (:ref:`theory §17 <theory-17>`): z is the Duhem operator of y with the slope functions
    :math:`f_+` on rising and :math:`f_-` on falling branches (Visintin, *Differential
    Models of Hysteresis*, Springer 1994; the semilinear Duhem model of Oh &
    Bernstein, "Semilinear Duhem model for rate-independent and rate-dependent hysteresis",
    IEEE Trans. Autom. Control 50(5), 2005). Rate independent: z depends on the path of y
    only. The :math:`\\phi_j` are the hat functions on n knots spaced uniformly over
    ``force_range`` (:math:`f_\\pm` interpolates its knot values linearly and is constant
    outside the range), so :math:`f_\\pm > 0` everywhere when every knot value is: z then
    rises with y on rising branches and falls on falling ones. The Bouc-Wen force
    (:math:`\\nu = 1`) is the special case :math:`f_\\pm(z) = \\alpha - \\beta z(\\pm\\gamma +
    \\delta\\,\\mathrm{sign}\\,z)`, piecewise linear with its kink at z = 0: the fit's grid
    (over the range its start estimates) places no knot there on purpose and approximates
    that shape rather than containing it.

    Parameters
    ----------
    mass, damping, stiffness : float
        :math:`m > 0`, :math:`c > 0`, :math:`k > 0` (input unit per output unit times
        s^2, s and 1).
    rising, falling : array_like, shape (n,)
        Knot values :math:`a^+_j`, :math:`a^-_j` of :math:`f_+` and :math:`f_-`, each
        positive (input unit per output unit), 2 <= n <= :data:`MAX_KNOTS`, the same n.
    force_range : array_like, shape (2,)
        The first and last knot :math:`(z_1, z_n)`, :math:`z_1 < z_n` (input unit).
    sample_time : float
        :math:`T_s > 0`, s.
    substeps : int, default 4
        RK4 steps per sample (1 to 64).
    input_unit, output_unit : str

    Notes
    -----
    State ``[y, y', u(k-1), z]``, zero at rest. ``substeps`` classical RK4 steps of
    :math:`T_s/\\text{substeps}` integrate :math:`(y, \\dot y, z)` over each sample, the input
    linear between its samples and s the sign of :math:`\\dot y` at every stage (the rate
    :math:`f_s(z)\\dot y` is continuous where s changes). Kernel:
    :func:`hystcomp._kernels.models.duhem_oscillator_step`, serving ``step`` and batch runs
    alike. :meth:`restoring_force` integrates the operator along a given displacement
    (:func:`hystcomp._kernels.models.duhem_operator_step`, RK4 in y); :meth:`feedforward`
    inverts the dynamics on a smooth reference.

    Examples
    --------
    With :math:`f_\\pm = 50` everywhere, :math:`z = 50 y` from rest and the static
    displacement under u = 1.5 is :math:`1.5 / (100 + 50)`:

    >>> m = DuhemOscillatorModel(1.0, 40.0, 100.0, [50.0, 50.0], [50.0, 50.0], [-1.0, 1.0],
    ...                          sample_time=1e-3)
    >>> round(float(m(np.full(10000, 1.5))[-1]), 9)
    0.01
    """

    def __init__(self, mass: float, damping: float, stiffness: float, rising, falling,
                 force_range, sample_time: float, substeps: int = 4, *,
                 input_unit: str = "", output_unit: str = "") -> None:
        name = type(self).__name__
        self.mass = as_float(mass, "mass", name, low=0.0, low_open=True)
        self.damping = as_float(damping, "damping", name, low=0.0, low_open=True)
        self.stiffness = as_float(stiffness, "stiffness", name, low=0.0, low_open=True)
        self.rising = frozen(_slope_knots(rising, "rising", name))
        self.falling = frozen(_slope_knots(falling, "falling", name))
        if self.falling.size != self.rising.size:
            raise ValidationError(f"falling of {name} must have as many knots as rising "
                                  f"({self.rising.size}); got {self.falling.size}")
        span = as_vector(force_range, "force_range", name, length=2)
        if not span[0] < span[1]:
            raise ValidationError(f"force_range of {name} must be increasing (z_1 < z_n); "
                                  f"got {span.tolist()!r}")
        self.force_range = frozen(span)
        self.sample_time = as_float(sample_time, "sample_time", name, low=0.0, low_open=True)
        if isinstance(substeps, float) and substeps.is_integer():
            substeps = int(substeps)   # a model file's numbers are read as floats
        self.substeps = as_int(substeps, "substeps", name, low=1, high=64)
        self.input_unit = check_unit(input_unit, "input_unit", name)
        self.output_unit = check_unit(output_unit, "output_unit", name)
        params = (self.mass, self.damping, self.stiffness, float(span[0]), float(span[1]),
                  self.rising.copy(), self.falling.copy(), self.substeps, self.sample_time)
        self._kernel = Kernel(_k.duhem_oscillator_step, params, np.zeros(4))

    @property
    def knots(self) -> np.ndarray:
        """The knots :math:`z_1 .. z_n` of the slope functions (input unit)."""
        return np.linspace(self.force_range[0], self.force_range[1], self.rising.size)

    @property
    def n_knots(self) -> int:
        """Number of knots n of each slope function."""
        return int(self.rising.size)

    def slope(self, z, rising: bool = True) -> np.ndarray:
        """:math:`f_+(z)` (``rising``) or :math:`f_-(z)` at the forces ``z`` (input unit)."""
        zs = as_vector(z, "z", f"{type(self).__name__}.slope")
        return np.interp(zs, self.knots, self.rising if rising else self.falling)

    def hysteretic_force(self, y) -> np.ndarray:
        """The Duhem operator :math:`z[y]` along a displacement ``y`` from rest (z = 0 at
        y = 0): ``substeps`` RK4 steps in y per sample of :math:`dz/dy = f_s(z)`, s the
        sign of the sample's increment (output unit in, input unit out)."""
        ys = as_signal(y, "y", f"{type(self).__name__}.hysteretic_force")
        z = np.empty(ys.size)
        simulate_kernel(_k.duhem_operator_step,
                        (float(self.force_range[0]), float(self.force_range[1]),
                         self.rising.copy(), self.falling.copy(), self.substeps),
                        np.zeros(2), ys, z)
        return z

    def restoring_force(self, y) -> np.ndarray:
        """:math:`k y + z[y]` along a displacement ``y`` (:meth:`hysteretic_force`)."""
        ys = as_signal(y, "y", f"{type(self).__name__}.restoring_force")
        return self.stiffness * ys + self.hysteretic_force(ys)

    def _fields(self) -> dict[str, Any]:
        return {"mass": self.mass, "damping": self.damping, "stiffness": self.stiffness,
                "rising": self.rising, "falling": self.falling,
                "force_range": self.force_range, "sample_time": self.sample_time,
                "substeps": self.substeps}

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(mass={self.mass:.6g}, damping={self.damping:.6g}, "
                f"stiffness={self.stiffness:.6g}, n_knots={self.n_knots}, "
                f"force_range=[{self.force_range[0]:.6g}, {self.force_range[1]:.6g}], "
                f"sample_time={self.sample_time:g})")
