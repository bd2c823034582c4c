"""Fits of the hysteretic oscillator (:class:`~hystcomp.models.HystereticOscillatorModel`,
:ref:`theory §17 <theory-17>`) and of the Duhem oscillator
(:class:`~hystcomp.models.DuhemOscillatorModel`, :func:`fit_duhem_oscillator`, which starts
from the former's equation error) by simulation error.

.. math::

    \\min_\\theta \\sum_{k} \\bigl(y(k) - \\hat y_\\theta(k)\\bigr)^2,\\qquad
    m\\ddot{\\hat y} + c\\dot{\\hat y} + g\\Bigl(k\\hat y + \\sum_i p_i F_{r_i}[\\hat y]\\Bigr) = u,
    \\quad g(w) = w + \\sum_j a_{2j+1} w^{2j+1}

with :math:`\\hat y_\\theta` the model's free run from rest (the output error), minimised by
:func:`scipy.optimize.least_squares` (trust region, forward-difference Jacobian over the
compiled simulation :func:`hystcomp._kernels.models.hysteretic_oscillator_step`) in
:math:`\\theta = (m, c, k, p_1..p_n, a_3, ..)`. The start is linear least squares on the
equation error of the PI force (g the identity), which is linear in :math:`(m, c, k, p)`:
:math:`L[u] = m\\,(L[y])'' + c\\,(L[y])' + k\\,L[y] + \\sum_i p_i L[F_{r_i}[y]]`, with the
plays run over the measured output, :math:`L` a zero-phase low-pass (a Butterworth filter
of order 4 run forwards and backwards, cutoff ``cutoff`` times the Nyquist frequency; it
commutes with the linear part, so the equation holds for the filtered signals) that keeps the
differentiated noise out, and the derivatives by central differences. With coefficients
(``degree`` above 1) the equation error :math:`L[u] - m(L[y])'' - c(L[y])' - L[g(k y +
\\sum_i p_i F_{r_i}[y])]` is then minimised in all of :math:`\\theta` by
:func:`scipy.optimize.least_squares`, adding one coefficient at a time from 0 at the previous
minimum (cheap: the plays along the measured output are fixed). A trial with a non-positive
m, c or k, a non-positive cumulative stiffness or a g that does not rise everywhere is given
a residual larger than any feasible one, which the trust region rejects.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from .._kernels import models as _k
from .._kernels.plants import simulate_kernel
from .._validation import as_float, as_int, as_thresholds, as_vector
from ..errors import ValidationError
from ..models import DuhemOscillatorModel, HystereticOscillatorModel, PIModel
from ..models.oscillator import (MAX_COEFFICIENTS, MAX_KNOTS, _output_map,
                                 _output_map_coefficients, _rising_output_map)
from ..plants import DEFAULT_SAMPLE_TIME
from .families import _record, _result
from .fit import FitResult, check_determined, threshold_grid

__all__ = ["fit_hysteretic_oscillator", "fit_duhem_oscillator"]

#: Relative margin within which the second-best start of :func:`fit_duhem_oscillator` (by its
#: free run's RMSE) ties with the best, and both are refined.
_SPLIT_TIE = 0.02


def _equation_error_start(u: np.ndarray, y: np.ndarray, thresholds: np.ndarray,
                          sample_time: float, cutoff: float, rows: slice, scale: np.ndarray,
                          iterations: int, tolerance: float) -> np.ndarray:
    """Least-squares ``(m, c, k, p_1..p_n, b_3..)`` of the filtered equation error over
    ``rows`` (module docstring), with the coefficients scaled, :math:`a = b /` ``scale``;
    ``thresholds`` empty fits the linear oscillator."""
    from scipy.signal import butter, filtfilt  # here: scipy.signal is slow to import

    b, a = butter(4, cutoff)
    yf = filtfilt(b, a, y)
    v = np.gradient(yf, sample_time)
    spring = (PIModel.structure(thresholds).regressors(y)[:, :-1] if thresholds.size
              else y[:, None])   # y and the plays
    inertia = np.column_stack((np.gradient(v, sample_time), v))
    uf = filtfilt(b, a, u)
    x = np.linalg.lstsq(np.column_stack((inertia, filtfilt(b, a, spring, axis=0)))[rows],
                        uf[rows], rcond=None)[0]
    n = spring.shape[1]

    def residual(theta: np.ndarray) -> np.ndarray:
        force = filtfilt(b, a, _output_map(spring @ theta[2:2 + n],
                                           theta[2 + n:] / scale[:theta.size - 2 - n]))
        return (inertia @ theta[:2] + force - uf)[rows]

    for _ in scale:   # one more coefficient at a time, each from 0
        x = least_squares(residual, np.append(x, 0.0), method="trf", x_scale="jac",
                          ftol=tolerance, xtol=tolerance, max_nfev=iterations).x
    return x


def _simulation_options(owner: str, sample_time, substeps, cutoff, iterations,
                        tolerance) -> tuple[float, int, float, int, float]:
    """The options both oscillator fits share, validated: ``T_s > 0``, RK4 ``substeps`` 1 to
    64, the start's low-pass ``cutoff`` in (0, 1) of Nyquist, the refinement's
    ``iterations >= 1`` and ``tolerance > 0``."""
    return (as_float(sample_time, "sample_time", owner, low=0.0, low_open=True),
            as_int(substeps, "substeps", owner, low=1, high=64),
            as_float(cutoff, "cutoff", owner, low=0.0, high=1.0, low_open=True,
                     high_open=True),
            as_int(iterations, "iterations", owner, low=1),
            as_float(tolerance, "tolerance", owner, low=0.0, low_open=True))


def _check_start(x: np.ndarray, owner: str) -> None:
    """Refuse a least-squares start ``x = (m, c, k, ..)`` of a non-positive m, c or k."""
    if not np.all(x[:3] > 0):
        raise ValidationError(f"the least-squares start of {owner} must have a positive "
                              f"mass, damping and stiffness; got {x[:3].tolist()!r}: check "
                              f"the record (a force in, a displacement out), its sample_time "
                              f"or the cutoff")


class _FreeRun:
    """The free-run output error of the fitted rows ``[kf, k1)``: a subclass gives the
    kernel's ``step``, its parameters and rest-state size of ``x`` (``None``: infeasible)."""

    step = None

    def __init__(self, u: np.ndarray, y: np.ndarray, kf: int, k1: int, substeps: int,
                 sample_time: float) -> None:
        self.u, self.y = u, y
        self.rows = slice(kf, k1)
        self.substeps, self.ts = substeps, sample_time
        self.rejected = np.full(k1 - kf, 1e3 * float(np.ptp(y[self.rows])))
        self._out = np.empty(u.size)

    def params(self, x: np.ndarray) -> tuple | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def error(self, x: np.ndarray) -> np.ndarray:
        """Free run minus measured output (``rejected`` for an infeasible ``x``)."""
        p = self.params(x)
        if p is None:
            return self.rejected
        params, n_state = p
        simulate_kernel(type(self).step, params, np.zeros(n_state), self.u, self._out)
        return self._out[self.rows] - self.y[self.rows]

    def residual(self, x: np.ndarray) -> np.ndarray:
        """What least squares minimises: :meth:`error`."""
        return self.error(x)

    def rmse(self, x: np.ndarray) -> float:
        """RMS of :meth:`error`."""
        return float(np.sqrt(np.mean(self.error(x) ** 2)))


class _OutputError(_FreeRun):
    """:class:`_FreeRun` of the hysteretic oscillator in ``x = (m, c, k, p, b)``, the
    coefficients scaled: :math:`a = b /` ``scale``."""

    step = _k.hysteretic_oscillator_step

    def __init__(self, thresholds: np.ndarray, u: np.ndarray, y: np.ndarray, kf: int, k1: int,
                 substeps: int, sample_time: float, scale: np.ndarray) -> None:
        super().__init__(u, y, kf, k1, substeps, sample_time)
        self.r, self.scale = thresholds, scale

    def feasible(self, x: np.ndarray) -> bool:
        """m, c, k and every cumulative stiffness positive, g rising."""
        p = x[3:3 + self.r.size]
        return bool(np.all(x[:3] > 0) and (p.size == 0 or np.min(x[2] + np.cumsum(p)) > 0)
                    and _rising_output_map(self.coefficients(x)))

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """The model's :math:`a_3, ..` of ``x``."""
        return x[3 + self.r.size:] / self.scale

    def params(self, x: np.ndarray) -> tuple | None:
        if not self.feasible(x):
            return None
        n = self.r.size
        return ((float(x[0]), float(x[1]), float(x[2]), self.r, x[3:3 + n].copy(),
                 _output_map_coefficients(self.coefficients(x)), self.substeps, self.ts),
                3 + n)


def fit_hysteretic_oscillator(u, y, *, n_operators: int = 10, thresholds=None,
                              degree: int = 1, sample_time: float = DEFAULT_SAMPLE_TIME,
                              substeps: int = 4, cutoff: float = 0.5, start: int = 0,
                              stop: int | None = None, warmup: int = 0, iterations: int = 30,
                              tolerance: float = 1e-8, check: bool = True,
                              input_unit: str = "", output_unit: str = "") -> FitResult:
    """Fit a :class:`~hystcomp.models.HystereticOscillatorModel` by simulation-error
    minimisation from the equation-error least-squares start (module docstring).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input force and measured displacement, sampled at ``sample_time``.
    n_operators : int, default 10
        Plays of the restoring force, on :func:`~hystcomp.identification.threshold_grid` of
        ``y`` over the window (ignored when ``thresholds`` is given); 0 fits the linear
        oscillator (no plays).
    thresholds : array_like, optional
        Explicit play thresholds (output unit).
    degree : int, default 1
        Odd degree of the output map g, 1 to ``2 MAX_COEFFICIENTS + 1`` (7): 1 fits the PI
        force (g the identity), 3 adds :math:`a_3 w^3`, 5 also :math:`a_5 w^5`, and so on.
    sample_time : float, default :data:`hystcomp.plants.DEFAULT_SAMPLE_TIME`
        :math:`T_s` of the record, s (``hystcomp identify`` passes the record's).
    substeps : int, default 4
        RK4 steps per sample of the model (1 to 64).
    cutoff : float in (0, 1), default 0.5
        Cutoff of the start's low-pass, a fraction of the Nyquist frequency: above the
        excitation's band, below the noise that differentiation amplifies.
    start, stop : int
        Fit window (the model runs from rest at sample 0).
    warmup : int, default 0
        Samples of the window that drive the model from rest but are not fitted (the
        transient from rest).
    iterations : int, default 30
        Most residual evaluations of the refinement between Jacobians (``max_nfev``).
    tolerance : float, default 1e-8
        ``ftol`` and ``xtol`` of :func:`scipy.optimize.least_squares`.
    check : bool, default True
        :func:`~hystcomp.identification.checks.check_fit` on the whole record (the output in
        range; there is no compensator in the contract to check).
    input_unit, output_unit : str

    Returns
    -------
    FitResult
        ``settings`` has the start's and the fit's RMSE over the fitted rows and the residual
        evaluations.

    Raises
    ------
    ValidationError
        A bad option, a record shorter than the parameters, or a start whose mass,
        damping or stiffness is not positive (the output does not respond to the input as
        an oscillator does).
    """
    owner = "fit_hysteretic_oscillator"
    t0 = time.perf_counter()
    us, ys, k0, k1, kf, history = _record(u, y, start, stop, owner, warmup)
    ts, n_sub, fc, n_iter, tol = _simulation_options(owner, sample_time, substeps, cutoff,
                                                     iterations, tolerance)
    n = as_int(n_operators, "n_operators", owner, low=0)
    deg = as_int(degree, "degree", owner, low=1, high=2 * MAX_COEFFICIENTS + 1)
    if deg % 2 == 0:
        raise ValidationError(f"degree of {owner} must be odd (the restoring force is odd); "
                              f"got {deg}")
    if thresholds is not None:
        r = as_thresholds(thresholds, "thresholds", owner)
    else:
        r = threshold_grid(ys[k0:k1], n) if n else np.zeros(0)
    check_determined(k1 - kf, 3 + r.size + deg // 2, owner)
    # b_j = a_j W^(2j) with W the input's RMS (the force's scale) is of order 1 for every j:
    # the forward differences of the Jacobian then step every a_j by the same relative force
    scale = np.mean(us[kf:k1] ** 2) ** np.arange(1, deg // 2 + 1)

    x0 = _equation_error_start(us, ys, r, ts, fc, slice(kf, k1), scale, n_iter, tol)
    _check_start(x0, owner)
    problem = _OutputError(r, us, ys, kf, k1, n_sub, ts, scale)
    if not problem.feasible(x0):   # a spring that softens below zero: start from the linear one
        x0[3:] = 0.0
    # one BLAS thread, as in fit_hammerstein: threaded OpenBLAS slows the trust region's SVD
    # down on shared cores
    with threadpool_limits(1, user_api="blas"):
        fit = least_squares(problem.residual, x0, method="trf", x_scale="jac", ftol=tol,
                            xtol=tol, max_nfev=n_iter)
    n = r.size
    model = HystereticOscillatorModel(fit.x[0], fit.x[1], fit.x[2], r, fit.x[3:3 + n], ts,
                                      n_sub, coefficients=problem.coefficients(fit.x),
                                      input_unit=input_unit, output_unit=output_unit)
    settings = {"model": "hysteretic-oscillator", "n_operators": int(n), "degree": deg,
                "sample_time": ts, "substeps": n_sub, "cutoff": fc,
                "start_rmse": problem.rmse(x0), "fit_rmse": problem.rmse(fit.x),
                "evaluations": int(fit.nfev)}
    return _result(model, us, ys, k0, k1, kf, history, settings, t0, check, inverse=False)


# -- Duhem oscillator -------------------------------------------------------------------------
def _hat_basis(z: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """The hat functions on ``knots`` at ``z``, shape ``(z.size, knots.size)``: row k holds the
    weights of linear interpolation at z(k), clipped to the knots."""
    return np.column_stack([np.interp(z, knots, e) for e in np.eye(knots.size)])


def _smoothness(n: int) -> np.ndarray:
    """Second differences of n knot values, shape ``(n - 2, n)``."""
    return np.diff(np.eye(n), 2, axis=0)


def _duhem_starts(u: np.ndarray, y: np.ndarray, thresholds: np.ndarray, n_knots: int,
                  sample_time: float, cutoff: float, rows: slice, smoothing: float,
                  iterations: int, tolerance: float, splits: np.ndarray, owner: str) -> list:
    """One candidate start of the Duhem fit (:func:`fit_duhem_oscillator`) per fraction of
    ``splits``: ``(m, c, k, ln a+, ln a-)``, the knots' range and the second-difference
    weight, all from one equation-error least squares of the PI oscillator."""
    from scipy.optimize import lsq_linear
    from scipy.signal import butter, filtfilt  # here: scipy.signal is slow to import

    x = _equation_error_start(u, y, thresholds, sample_time, cutoff, rows, np.zeros(0),
                              iterations, tolerance)
    _check_start(x, owner)
    yf = filtfilt(*butter(4, cutoff), y)
    force = PIModel(0.0, thresholds, x[3:])(yf) if thresholds.size else np.zeros(y.size)
    least = float(np.min(np.concatenate(([x[2]], x[2] + np.cumsum(x[3:])))))
    if not least > 0:
        raise ValidationError(f"the PI start of {owner} must have a positive least "
                              f"stiffness; got {least!r}")
    dy = np.diff(yf[rows])
    d2 = _smoothness(n_knots)
    starts = []
    for fraction in splits:
        k = fraction * least
        z0 = (x[2] - k) * yf + force   # the PI force less a fraction of its least stiffness
        span = float(np.ptp(z0[rows]))
        if not span > 0:
            raise ValidationError(f"the PI start of {owner} must have a hysteretic force "
                                  f"that varies; got a range of {span!r} at the split "
                                  f"{fraction!r}")
        force_range = (float(np.min(z0[rows])) - 0.05 * span,
                       float(np.max(z0[rows])) + 0.05 * span)
        dz = np.diff(z0[rows])
        basis = (_hat_basis(0.5 * (z0[rows][1:] + z0[rows][:-1]),
                            np.linspace(*force_range, n_knots)) * dy[:, None])
        slopes = []
        for branch in (dy > 0, dy <= 0):
            w = smoothing * np.sqrt(branch.sum() / n_knots * np.mean(dy[branch] ** 2))
            slopes.append(lsq_linear(np.vstack((basis[branch], w * d2)),
                                     np.concatenate((dz[branch], np.zeros(n_knots - 2))),
                                     bounds=(0.01 * k, np.inf)).x)
        # the penalty of the output error: the same weight per row, a force turned into a
        # displacement by the start's stiffness after a reversal
        weight = (smoothing * np.sqrt(dy.size / n_knots * np.mean(dy ** 2))
                  / (k + float(np.mean(slopes))))
        starts.append((np.concatenate((x[:2], [k], *np.log(slopes))), force_range, weight))
    return starts


class _DuhemOutputError(_FreeRun):
    """:class:`_FreeRun` of the Duhem oscillator in ``x = (m, c, k, ln a+, ln a-)`` (the knot
    values positive by construction), the residual extended by ``weight`` times the knot
    values' second differences."""

    step = _k.duhem_oscillator_step

    def __init__(self, force_range: tuple[float, float], weight: float, u: np.ndarray,
                 y: np.ndarray, kf: int, k1: int, substeps: int, sample_time: float) -> None:
        super().__init__(u, y, kf, k1, substeps, sample_time)
        self.force_range, self.weight = force_range, weight

    @staticmethod
    def slopes(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The knot values ``(a+, a-)`` of ``x``."""
        n = (x.size - 3) // 2
        return np.exp(x[3:3 + n]), np.exp(x[3 + n:])

    def params(self, x: np.ndarray) -> tuple | None:
        if not np.all(x[:3] > 0):
            return None
        return ((float(x[0]), float(x[1]), float(x[2]), *self.force_range,
                 *self.slopes(x), self.substeps, self.ts), 4)

    def residual(self, x: np.ndarray) -> np.ndarray:
        rising, falling = self.slopes(x)
        d2 = _smoothness(rising.size)
        return np.concatenate((self.error(x), self.weight * (d2 @ rising),
                               self.weight * (d2 @ falling)))


def fit_duhem_oscillator(u, y, *, n_knots: int = 16, n_operators: int = 10,
                         smoothing: float = 0.1, splits=(0.3, 0.5, 0.7, 0.9),
                         sample_time: float = DEFAULT_SAMPLE_TIME,
                         substeps: int = 4, cutoff: float = 0.5, start: int = 0,
                         stop: int | None = None, warmup: int = 0, iterations: int = 30,
                         tolerance: float = 1e-8, check: bool = True, input_unit: str = "",
                         output_unit: str = "") -> FitResult:
    """Fit a :class:`~hystcomp.models.DuhemOscillatorModel` by simulation-error
    minimisation.

    .. math::

        \\min_\\theta \\sum_k \\bigl(y(k) - \\hat y_\\theta(k)\\bigr)^2 + \\lambda^2 \\sum_\\pm
        \\sum_j \\bigl(a^\\pm_{j-1} - 2a^\\pm_j + a^\\pm_{j+1}\\bigr)^2,\\qquad
        m\\ddot{\\hat y} + c\\dot{\\hat y} + k\\hat y + z = u,\\quad \\dot z = f_s(z)\\dot{\\hat y}

    over :math:`\\theta = (m, c, k, a^+, a^-)`, every one positive, by
    :func:`scipy.optimize.least_squares` (trust region, forward-difference Jacobian over the
    compiled simulation :func:`hystcomp._kernels.models.duhem_oscillator_step`; an infeasible
    trial gets a residual larger than any feasible one). The second differences keep knot
    values that the record hardly visits near their neighbours. The start
    (:ref:`theory §17 <theory-17>`):
    the PI oscillator's equation-error least squares (as in
    :func:`fit_hysteretic_oscillator`, ``n_operators`` plays) gives m, c and the PI force
    H[y] along the low-passed output; for each fraction :math:`\\rho` of ``splits`` a
    candidate puts k at :math:`\\rho` times its least stiffness (the smallest cumulative
    :math:`k + p_1 + \\dots + p_j`), so :math:`z_0 = H[y] - k y` rises on rising branches;
    the knots span :math:`z_0`'s range and 5 % beyond each end; each slope function is the
    bounded linear least squares (:func:`scipy.optimize.lsq_linear`, knot values at least
    1 % of k, the same second-difference penalty) of the equation error
    :math:`\\Delta z_0(k) = f_s(\\bar z_0(k))\\,\\Delta y(k)` on the samples of its branch,
    :math:`\\bar z_0` the midpoint of each step. Each candidate runs free once over the window
    and the one of least output RMSE is refined, the second best too when its RMSE is within
    2 % of the best's (the refinement of less output RMSE is kept): the equation error does
    not determine :math:`\\rho` (every split gives the same force :math:`k y + z_0`), and a
    refinement from a poor split can stop in a local minimum.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input force and measured displacement, sampled at ``sample_time``.
    n_knots : int, default 16
        Knots of each slope function, 3 to :data:`~hystcomp.models.oscillator.MAX_KNOTS`.
    n_operators : int, default 10
        Plays of the start's PI force, on :func:`~hystcomp.identification.threshold_grid` of
        ``y`` over the window, at least 1.
    smoothing : float, default 0.1
        :math:`\\mu \\ge 0`, the weight of the second differences relative to one row of the
        error: :math:`\\lambda = \\mu\\,\\sqrt{N/n}\\,\\mathrm{rms}(\\Delta y)/k_0` with N
        the fitted rows, n the knots and :math:`k_0` the start's stiffness after a reversal
        (k plus the mean knot value), so that the penalty is dimensionless in the force's
        and the displacement's scale; 0 leaves the knots free.
    splits : array_like of float in (0, 1), default (0.3, 0.5, 0.7, 0.9)
        The candidate starts' k as fractions of the PI start's least stiffness; one
        fraction skips the choice.
    sample_time, substeps, cutoff, start, stop, warmup, iterations, tolerance, check
        As :func:`fit_hysteretic_oscillator`.
    input_unit, output_unit : str

    Returns
    -------
    FitResult
        ``settings`` has the candidates' free-run RMSE over the fitted rows (``split_rmse``,
        one per fraction of ``splits``), the fractions refined (``refined``) and the chosen
        one (``split``), its start's and its fit's RMSE and its residual evaluations.

    Raises
    ------
    ValidationError
        A bad option, a record shorter than the parameters, or a start whose mass, damping,
        stiffness or hysteretic force is not positive (the output does not respond to the
        input as an oscillator does).
    """
    owner = "fit_duhem_oscillator"
    t0 = time.perf_counter()
    us, ys, k0, k1, kf, history = _record(u, y, start, stop, owner, warmup)
    ts, n_sub, fc, n_iter, tol = _simulation_options(owner, sample_time, substeps, cutoff,
                                                     iterations, tolerance)
    n = as_int(n_knots, "n_knots", owner, low=3, high=MAX_KNOTS)
    n_plays = as_int(n_operators, "n_operators", owner, low=1)
    mu = as_float(smoothing, "smoothing", owner, low=0.0)
    fractions = as_vector(splits, "splits", owner)
    if not np.all((fractions > 0) & (fractions < 1)):
        raise ValidationError(f"splits of {owner} must lie in (0, 1) (fractions of the least "
                              f"stiffness); got {fractions.tolist()!r}")
    check_determined(k1 - kf, 3 + 2 * n, owner)
    r = threshold_grid(ys[k0:k1], n_plays)
    starts = [(x0, _DuhemOutputError(force_range, weight, us, ys, kf, k1, n_sub, ts))
              for x0, force_range, weight in _duhem_starts(us, ys, r, n, ts, fc, slice(kf, k1),
                                                           mu, n_iter, tol, fractions, owner)]
    start_rmse = [problem.rmse(x0) for x0, problem in starts]   # one free run each
    order = np.argsort(start_rmse)
    refined = [int(j) for j in order[:2]
               if start_rmse[j] <= (1.0 + _SPLIT_TIE) * start_rmse[order[0]]]
    fits = []
    for j in refined:
        x0, problem = starts[j]
        # m, c and k on the scale of their start, the knot values' logarithms on 0.1 (steps
        # of some 10 %): the Jacobian's scale would let the knots the record hardly visits jump
        scale = np.concatenate((x0[:3], np.full(2 * n, 0.1)))
        with threadpool_limits(1, user_api="blas"):   # as in fit_hysteretic_oscillator
            fit = least_squares(problem.residual, x0, method="trf", x_scale=scale, ftol=tol,
                                xtol=tol, max_nfev=n_iter)
        fits.append((problem.rmse(fit.x), j, fit))
    fit_rmse, best, fit = min(fits, key=lambda f: f[0])
    problem = starts[best][1]
    model = DuhemOscillatorModel(fit.x[0], fit.x[1], fit.x[2], *problem.slopes(fit.x),
                                 problem.force_range, ts, n_sub, input_unit=input_unit,
                                 output_unit=output_unit)
    settings = {"model": "duhem-oscillator", "n_knots": n, "n_operators": n_plays,
                "smoothing": mu, "sample_time": ts, "substeps": n_sub, "cutoff": fc,
                "splits": fractions.tolist(), "split_rmse": start_rmse,
                "refined": [float(fractions[j]) for j in refined],
                "split": float(fractions[best]), "start_rmse": start_rmse[best],
                "fit_rmse": fit_rmse, "evaluations": int(fit.nfev)}
    return _result(model, us, ys, k0, k1, kf, history, settings, t0, check, inverse=False)
