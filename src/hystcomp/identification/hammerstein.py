"""Fit of the Hammerstein model (:class:`~hystcomp.models.HammersteinModel`, theory §17) by
simulation error.

.. math::

    \\min_\\theta \\sum_{k} \\bigl(y(k) - \\hat y_\\theta(k)\\bigr)^2,\\qquad
    \\hat y_\\theta = G_\\theta(q)\\bigl[H_\\theta[u]\\bigr]

with :math:`\\hat y_\\theta` the model's free run from rest (the output error, not the
one-step-ahead equation error), minimised by :func:`scipy.optimize.least_squares` (trust
region) over the compiled simulation
(:func:`hystcomp._kernels.models.hammerstein_step`). The start is linear least squares in two
stages: the static PI fit ignoring the dynamics (:math:`H_0`, with
:func:`~hystcomp.identification.fit_pi`'s invertibility constraints), then the ARX fit of the
output on :math:`v_0 = H_0[u] - c_0` (:math:`c_0` the static fit's offset),
:math:`y(k) - c_0 = -\\sum_i a_i (y(k-i) - c_0) + \\sum_j b_j v_0(k-j)` (its unstable poles
reflected into the unit circle), scaled to unit static gain with the gain moved into H.

The parameters of the refinement are H's cumulative slopes
:math:`P_i = p_0 + p_1 + \\dots + p_i` (bounded below by :math:`\\varepsilon R_y/R_u`, so H
stays invertible), the output offset c, :math:`a_1..a_{n_a}` and :math:`b_1..b_{n_b-1}`, with
:math:`b_0 = 1 + \\sum_i a_i - \\sum_{j \\ge 1} b_j` (unit static gain: the scale shared by H and
G is H's). The Jacobian is exact: the output is :math:`G[\\Psi P] + c` with :math:`\\Psi` the
PI regressors in the cumulative slopes, so :math:`\\partial y/\\partial P = G[\\Psi]`,
:math:`\\partial y/\\partial a_i = A^{-1}[v - q^{-i} g]` and
:math:`\\partial y/\\partial b_j = A^{-1}[q^{-j} v - v]` (:math:`g = G[v]`; the :math:`v` terms
from :math:`b_0`), each a linear filter from rest. A trial whose poles leave the circle of
radius ``max_radius`` (or, with ``minimum_phase``, whose zeros leave that of
``max_zero_radius``) is given a residual larger than any feasible one, which the trust region
rejects: the fitted G is stable (and minimum phase, so the model has a stable compensator).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from .._kernels import models as _k
from .._kernels.plants import simulate_kernel
from .._validation import as_float, as_int, as_thresholds
from ..errors import RangeWarning, ValidationError
from ..models import HammersteinModel, PIModel
from ..models._base import lag_pole
from ..models.hammerstein import _radius
from ..plants import DEFAULT_SAMPLE_TIME
from .cross_validation import MIN_BLOCK_RANGE, _stride, rate_segments
from .estimators import ConstrainedLS
from .families import _record, _result
from .fit import REGULARIZATION, FitResult, check_determined, fit_model, threshold_grid
from .rate_pi import _search_range, search_time_constant, time_constant_grid

__all__ = ["fit_hammerstein", "fit_static_hammerstein"]


def _feasible(a: np.ndarray, b: np.ndarray, radius: float, zero_radius: float | None) -> bool:
    """Poles of ``1 + a_1 z^-1 + ...`` inside ``radius`` and, unless ``zero_radius`` is None,
    ``b_0 != 0`` and the zeros of ``b`` inside ``zero_radius``."""
    if a.size and _radius(np.concatenate(([1.0], a))) >= radius:
        return False
    return not (zero_radius is not None and b.size > 1 and (
        b[0] == 0.0 or _radius(b) >= zero_radius))


def _dynamics_jacobian(v: np.ndarray, g: np.ndarray, den: np.ndarray, nb: int, rows,
                       out: np.ndarray) -> None:
    """``out[:, :na + nb - 1]`` = the derivatives of g = G[v] in ``a_1..a_na`` and
    ``b_1..b_{nb-1}`` (with :math:`b_0 = 1 + \\sum a - \\sum_{j \\ge 1} b_j`) over ``rows``:
    :math:`A^{-1}[v - q^{-i} g]` and :math:`A^{-1}[q^{-j} v - v]` (module docstring)."""
    from scipy.signal import lfilter  # here: scipy.signal costs 0.2-0.6 s of CPU to import

    na = den.size - 1
    for i in range(1, na + 1):
        out[:, i - 1] = lfilter([1.0], den, v - _shift(g, i))[rows]
    for j in range(1, nb):
        out[:, na + j - 1] = lfilter([1.0], den, _shift(v, j) - v)[rows]


def _lagged(x: np.ndarray, lags: range, rows: np.ndarray) -> np.ndarray:
    """Columns ``x(k - l)`` for ``l`` in ``lags`` at the sample indices ``rows``."""
    return np.stack([x[rows - l] for l in lags], axis=1) if len(lags) else np.empty((rows.size, 0))


def _shift(x: np.ndarray, lag: int) -> np.ndarray:
    """``x(k - lag)``, zero before the record (the rest state)."""
    return np.concatenate((np.zeros(lag), x[:-lag]))


def _slowest_segment(u: np.ndarray, start: int, stop: int) -> tuple[int, int, int]:
    """``(a, b, stride)``: the slowest rate segment of ``start <= k < stop``
    (:func:`~hystcomp.identification.cross_validation.rate_segments`, reversals of
    :data:`~hystcomp.identification.cross_validation.MIN_BLOCK_RANGE` of the window's input
    range, as the cross-validation cuts them) and the largest stride that keeps
    :data:`~hystcomp.identification.cross_validation.SCORING_HALF_PERIOD` samples in its
    half-period; ``(start, stop, 1)`` on a record at one rate."""
    reversal = MIN_BLOCK_RANGE * float(np.ptp(u[start:stop]))
    segments = rate_segments(u, start, stop, reversal) if reversal > 0.0 else []
    if len(segments) < 2:
        return start, stop, 1
    slowest = max(segments, key=lambda seg: seg[2])
    return slowest[0], slowest[1], _stride([slowest])


def _reflected(a: np.ndarray, max_radius: float) -> np.ndarray:
    """``a`` with every pole of modulus >= ``max_radius`` reflected (1/conj) and kept below it."""
    if not a.size:
        return a
    poles = np.roots(np.concatenate(([1.0], a)))
    big = np.abs(poles) >= max_radius
    poles[big] = 1.0 / np.conj(poles[big])
    r = np.abs(poles)
    poles = np.where(r >= max_radius, poles * (0.99 * max_radius / np.maximum(r, 1e-300)), poles)
    return np.real(np.poly(poles))[1:]


def _arx(v: np.ndarray, y: np.ndarray, na: int, nb: int, first: int, stop: int
         ) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares ARX estimate ``(a, b)`` of y on v over the rows ``[first, stop)`` (those
    whose lags lie in the record)."""
    rows = np.arange(max(first, na, nb - 1), stop)
    Phi = np.hstack((-_lagged(y, range(1, na + 1), rows), _lagged(v, range(nb), rows)))
    theta = np.linalg.lstsq(Phi, y[rows], rcond=None)[0]
    return theta[:na], theta[na:]


def _arx_start(w: np.ndarray, target: np.ndarray, n_a: int, n_b: int, kf: int, k1: int,
               radius: float, owner: str, source: str) -> tuple[np.ndarray, np.ndarray, float]:
    """The linear least-squares start of G from ``w`` to ``target`` over ``[kf, k1)``: the ARX
    estimate (:func:`_arx`) with its poles reflected inside ``radius`` (:func:`_reflected`)
    and its static gain, which must be positive (``source`` names what G follows)."""
    a0, b0 = _arx(w, target, n_a, n_b, kf, k1)
    a0 = _reflected(a0, radius)
    gain = float(np.sum(b0)) / (1.0 + float(np.sum(a0)))
    if not gain > 0:
        raise ValidationError(f"the least-squares start of {owner} has no positive static "
                              f"gain (the output does not follow {source}; got {gain!r}): "
                              f"check the record or the orders na, nb")
    return a0, b0, gain


class _OutputError:
    """The free-run output error of the fitted rows ``[kf, k1)`` and its exact Jacobian in
    ``x = [P_0..P_n, c, a_1..a_na, b_1..b_{nb-1}]`` (module docstring); ``zero_radius`` None
    leaves the zeros free."""

    def __init__(self, thresholds: np.ndarray, u: np.ndarray, y: np.ndarray, kf: int, k1: int,
                 na: int, nb: int, radius: float, zero_radius: float | None) -> None:
        self.r, self.u, self.y = thresholds, u, y
        self.rows = slice(kf, k1)
        self.n, self.na, self.nb = thresholds.size, na, nb
        self.radius, self.zero_radius = radius, zero_radius
        self.rejected = np.full(k1 - kf, 1e3 * float(np.ptp(y[self.rows])))
        self._out = np.empty(u.size)
        # v = psi @ P: the PI regressors in the cumulative slopes (p_i = P_i - P_{i-1})
        phi = PIModel.structure(thresholds).regressors(u)[:, :-1]
        self.psi = phi - np.pad(phi[:, 1:], ((0, 0), (0, 1)))

    def parts(self, x: np.ndarray):
        """``(p0, p, c, a, b)`` of ``x``, with :math:`b_0 = 1 + \\sum a - \\sum_{j \\ge 1} b_j`."""
        n, na = self.n, self.na
        s, c = x[:n + 1], float(x[n + 1])
        a, tail = x[n + 2:n + 2 + na], x[n + 2 + na:]
        b = np.concatenate(([1.0 + np.sum(a) - np.sum(tail)], tail))
        return float(s[0]), np.diff(s), c, a, b

    def feasible(self, x: np.ndarray) -> bool:
        """Poles inside ``radius`` and, unless free, zeros inside ``zero_radius``."""
        _, _, _, a, b = self.parts(x)
        return _feasible(a, b, self.radius, self.zero_radius)

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Free run minus measured output (``rejected`` for an infeasible ``x``)."""
        if not self.feasible(x):
            return self.rejected
        p0, p, c, a, b = self.parts(x)
        simulate_kernel(_k.hammerstein_step, (self.r, p, p0, a, b, c, False),
                        np.zeros(self.n + self.na + self.nb - 1), self.u, self._out)
        return self._out[self.rows] - self.y[self.rows]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """:math:`\\partial y/\\partial x` over the fitted rows, by linear filters from rest."""
        from scipy.signal import lfilter  # here: scipy.signal costs 0.2-0.6 s of CPU to import

        n, rows = self.n, self.rows
        _, _, _, a, b = self.parts(x)
        den = np.concatenate(([1.0], a))
        v = self.psi @ x[:n + 1]
        g = lfilter(b, den, v)
        J = np.empty((self.rejected.size, x.size))
        J[:, :n + 1] = lfilter(b, den, self.psi, axis=0)[rows]
        J[:, n + 1] = 1.0
        _dynamics_jacobian(v, g, den, self.nb, rows, J[:, n + 2:])
        return J

    def rmse(self, x: np.ndarray) -> float:
        """RMS of :meth:`residual`."""
        return float(np.sqrt(np.mean(self.residual(x) ** 2)))


def fit_hammerstein(u, y, *, n_operators: int = 20, thresholds=None, na: int = 2, nb: int = 2,
                    sample_time: float = DEFAULT_SAMPLE_TIME, start: int = 0,
                    stop: int | None = None, warmup: int = 0, min_slope: float = 1e-3,
                    minimum_phase: bool = True, max_radius: float = 0.9999,
                    max_zero_radius: float = 0.99,
                    regularization: float = REGULARIZATION, iterations: int = 100,
                    tolerance: float = 1e-10, check: bool = True, input_unit: str = "",
                    output_unit: str = "") -> FitResult:
    """Fit a :class:`~hystcomp.models.HammersteinModel` by simulation-error minimisation
    from a two-stage least-squares start (module docstring).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Actuator input and measured output, sampled at ``sample_time``.
    n_operators : int, default 20
        Plays of H, on :func:`~hystcomp.identification.threshold_grid` of ``u`` over the
        window (ignored when ``thresholds`` is given).
    thresholds : array_like, optional
        Explicit play thresholds.
    na, nb : int, default 2, 2
        Orders of G: ``na >= 0`` poles, ``nb >= 1`` numerator coefficients ``b_0..b_{nb-1}``.
    sample_time : float, default :data:`hystcomp.plants.DEFAULT_SAMPLE_TIME`
        :math:`T_s` of the record, s (``hystcomp identify`` passes the record's).
    start, stop : int
        Fit window (the model runs from rest at sample 0).
    warmup : int, default 0
        Samples of the window that drive the model from rest but are not fitted (the
        dynamics' transient from rest is part of the free run).
    min_slope : float in (0, 1], default 1e-3
        :math:`\\varepsilon` of H's invertibility bounds (as in
        :func:`~hystcomp.identification.fit_pi`).
    minimum_phase : bool, default True
        Keep G's zeros inside ``max_radius`` too (the model then has a stable compensator);
        False fits a forward model only.
    max_radius : float in (0, 1), default 0.9999
        Largest pole modulus a trial may have (a pole of 0.9999 is a time constant of 10,000
        samples).
    max_zero_radius : float in (0, 1), default 0.99
        Largest zero modulus a trial may have with ``minimum_phase``. A ZOH-sampled lag of
        relative degree 2 has a sampling zero near -1 (-0.935 for 40 Hz, zeta = 0.4 at
        1 ms), and the compensator's v rings at the Nyquist frequency with the zero's modulus
        as its decay per sample: the bound keeps that ringing short.
    regularization : float, default :data:`~hystcomp.identification.REGULARIZATION`
        Relative ridge of the play weights of the static start.
    iterations : int, default 100
        Most residual evaluations of the refinement (``max_nfev``).
    tolerance : float, default 1e-10
        ``ftol`` and ``xtol`` of :func:`scipy.optimize.least_squares`.
    check : bool, default True
        :func:`~hystcomp.identification.checks.check_fit` on the whole record (the output in
        range), without running the compensator on the measured output: the inverse of G
        amplifies measurement noise by up to :math:`1/|b_0|` per sample, so its command on a
        noisy record says nothing about the command on a reference.
    input_unit, output_unit : str

    Returns
    -------
    FitResult
        ``settings`` has the orders, the start's and the fit's RMSE over the fitted rows,
        the residual evaluations, ``pole_radius`` and ``zero_radius``.

    Raises
    ------
    ValidationError
        A bad option, a record shorter than the parameters (or than the orders), or a start
        without positive static gain.
    """
    owner = "fit_hammerstein"
    t0 = time.perf_counter()
    us, ys, k0, k1, kf, history = _record(u, y, start, stop, owner, warmup)
    ts = as_float(sample_time, "sample_time", owner, low=0.0, low_open=True)
    n = as_int(n_operators, "n_operators", owner, low=1)
    n_a = as_int(na, "na", owner, low=0)
    n_b = as_int(nb, "nb", owner, low=1)
    eps = as_float(min_slope, "min_slope", owner, low=0.0, high=1.0, low_open=True)
    radius = as_float(max_radius, "max_radius", owner, low=0.0, high=1.0, low_open=True,
                      high_open=True)
    zero_radius = as_float(max_zero_radius, "max_zero_radius", owner, low=0.0, high=1.0,
                           low_open=True, high_open=True)
    rho = as_float(regularization, "regularization", owner, low=0.0)
    n_iter = as_int(iterations, "iterations", owner, low=1)
    tol = as_float(tolerance, "tolerance", owner, low=0.0, low_open=True)
    if not isinstance(minimum_phase, bool):
        raise TypeError(f"minimum_phase of {owner} must be a bool; got "
                        f"{type(minimum_phase).__name__}")
    r = (threshold_grid(us[k0:k1], n) if thresholds is None
         else as_thresholds(thresholds, "thresholds", owner))
    n = r.size
    check_determined(k1 - kf - max(n_a, n_b - 1), n + 1 + n_a + n_b, owner)

    # stage 1: the static PI (invertible), stage 2: ARX of y on its output
    floor = eps * float(np.ptp(ys[kf:k1])) / float(np.ptp(us[k0:k1]))
    ridge = np.concatenate(([0.0], np.full(n, rho), [0.0])) if rho > 0 else None
    structure = PIModel.structure(r)
    h0, _ = fit_model(structure, us, ys,
                      ConstrainedLS(structure.invertibility_constraints(floor)),
                      start=kf, stop=k1, ridge=ridge)
    c0 = h0.offset
    a0, b0, gain = _arx_start(h0(us) - c0, ys - c0, n_a, n_b, kf, k1, radius, owner,
                              "the hysteresis")
    slopes0 = np.maximum(gain * h0.cumulative_slopes, floor)
    x0 = np.concatenate((slopes0, [c0], a0, b0[1:] / gain))

    problem = _OutputError(r, us, ys, kf, k1, n_a, n_b, radius,
                           zero_radius if minimum_phase else None)
    if not problem.feasible(x0):   # a non-minimum-phase ARX start: start without zeros
        x0[n + 2 + n_a:] = 0.0
    lower = np.concatenate((np.full(n + 1, floor), np.full(x0.size - n - 1, -np.inf)))
    # one BLAS thread: the trust region's SVD of the (N, q) Jacobian is small, and threaded
    # OpenBLAS slows it down 15x on shared cores (measured: 20,000 samples, 2 loaded cores)
    with threadpool_limits(1, user_api="blas"):
        fit = least_squares(problem.residual, x0, jac=problem.jacobian,
                            bounds=(lower, np.inf), method="trf", x_scale="jac", ftol=tol,
                            xtol=tol, max_nfev=n_iter)
    p0, p, c, a, b = problem.parts(fit.x)
    model = HammersteinModel(p0, r, p, a, b, ts, c, input_unit=input_unit,
                             output_unit=output_unit)
    settings = {"model": "hammerstein", "n_operators": n, "na": n_a, "nb": n_b,
                "sample_time": ts, "min_slope": eps, "minimum_phase": minimum_phase,
                "max_radius": radius, "max_zero_radius": zero_radius, "regularization": rho,
                "start_rmse": problem.rmse(x0), "fit_rmse": problem.rmse(fit.x),
                "evaluations": int(fit.nfev),
                "pole_radius": model.pole_radius, "zero_radius": model.zero_radius}
    if check and minimum_phase:
        model.inverse()   # InversionError if not compensable (not expected: kept feasible)
    return _result(model, us, ys, k0, k1, kf, history, settings, t0, check, inverse=False)


class _DynamicsError:
    """The free-run output error of G alone, :math:`G[w] - (y - c)` over ``rows``, and its
    exact Jacobian in ``x = [a_1..a_na, b_1..b_{nb-1}]`` (:func:`fit_static_hammerstein`)."""

    def __init__(self, w: np.ndarray, target: np.ndarray, rows: slice, na: int,
                 radius: float, zero_radius: float) -> None:
        self.w, self.target, self.rows, self.na = w, target, rows, na
        self.radius, self.zero_radius = radius, zero_radius
        self.rejected = np.full(target[rows].size, 1e3 * float(np.ptp(target[rows])))

    def parts(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(a, b)`` of ``x``, with :math:`b_0 = 1 + \\sum a - \\sum_{j \\ge 1} b_j`."""
        a, tail = x[:self.na], x[self.na:]
        return a, np.concatenate(([1.0 + np.sum(a) - np.sum(tail)], tail))

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Free run minus target (``rejected`` for unstable poles or outlying zeros)."""
        from scipy.signal import lfilter

        a, b = self.parts(x)
        if not _feasible(a, b, self.radius, self.zero_radius):
            return self.rejected
        g = lfilter(b, np.concatenate(([1.0], a)), self.w)
        return g[self.rows] - self.target[self.rows]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        from scipy.signal import lfilter

        a, b = self.parts(x)
        den = np.concatenate(([1.0], a))
        J = np.empty((self.rejected.size, x.size))
        _dynamics_jacobian(self.w, lfilter(b, den, self.w), den, b.size, self.rows, J)
        return J

    def rmse(self, x: np.ndarray) -> float:
        """RMS of :meth:`residual`."""
        return float(np.sqrt(np.mean(self.residual(x) ** 2)))


def fit_static_hammerstein(u, y, *, static_size: int = 20, base: str = "kp", static=None,
                           na: int = 2, nb: int = 1, sample_time: float = DEFAULT_SAMPLE_TIME,
                           input_time_constant: float | None = 0.0,
                           time_constant_range=None, static_rows: slice | None = None,
                           start: int = 0, stop: int | None = None,
                           max_radius: float = 0.9999, max_zero_radius: float = 0.99,
                           iterations: int = 100, tolerance: float = 1e-10, check: bool = True,
                           input_unit: str = "", output_unit: str = "") -> FitResult:
    """Fit a :class:`~hystcomp.models.StaticHammersteinModel`: an input lag L, a static model
    S, then G by free-run output error with S's output as G's input.

    .. math::

        \\min_{a, b} \\sum_k \\bigl(y(k) - c - G_{a,b}(q)[S[L_{\\tau}[u]] - c](k)\\bigr)^2,
        \\qquad B(1) = A(1)

    (:ref:`theory §17 <theory-17>`), with :math:`c` S's first output on the window (G
    starts at rest there). S is ``static`` as given (e.g. fitted on a slow part of the
    record, where the lags open no loops) or the family ``base`` fitted at ``static_size``
    to the lagged input :math:`L_\\tau[u]` and the output (L = 1 for :math:`\\tau = 0`) on
    ``static_rows``, by default the slowest rate segment of the window
    (:func:`~hystcomp.identification.cross_validation.rate_segments`, with its history
    before it, on every stride-th sample keeping
    :data:`~hystcomp.identification.cross_validation.SCORING_HALF_PERIOD` in its
    half-period; the window on a record at one rate): there only the lags before the
    hysteresis shift the loop, while on the fast segments the dynamics after it open the loop
    too, which S fitted there would absorb and the lag search would then overrate. The
    start is the ARX fit of :math:`y - c` on :math:`w = S[L_\\tau[u]] - c`
    (unstable poles reflected), scaled to unit static gain; the refinement is
    :func:`scipy.optimize.least_squares` over :math:`a_1..a_{n_a}, b_1..b_{n_b-1}`
    (:math:`b_0 = 1 + \\sum a - \\sum_{j \\ge 1} b_j`) with the exact Jacobian of
    :func:`fit_hammerstein`; a trial with a pole outside ``max_radius`` or a zero outside
    ``max_zero_radius`` is rejected, so G is stable and minimum phase and the model has a
    stable exact compensator. With ``input_time_constant=None``, :math:`\\tau` is searched
    as :func:`~hystcomp.identification.fit_rate_pi` searches its rate's time constant: the
    fit above (S refitted unless given, then G) at 0 and at log-spaced values of
    ``time_constant_range``, then a bounded search of :math:`\\ln\\tau` between the best
    value's neighbours, the lowest squared output error kept
    (:func:`~hystcomp.identification.rate_pi.search_time_constant`).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Actuator input and measured output at ``sample_time``.
    static_size : int, default 20
        Size of ``base``'s fit (its operators, plays or levels); ignored with ``static``.
    base : str, default "kp"
        A rate-independent forward family with an inverse (``mpi``, ``gpi``, ``kp``, ...).
    static : model, optional
        A fitted static model used as S (then ``base`` and ``static_size`` are ignored).
    na, nb : int, default 2, 1
        Orders of G: ``na >= 0`` poles, ``nb >= 1`` numerator coefficients. The default G
        has no zeros (nothing for its inverse to ring on): on the MSMA with rate dependence
        it fitted better than ``nb = 2``, whose zero went to the bound near -1 (``hystcomp
        reproduce``'s rates section).
    sample_time : float, default :data:`hystcomp.plants.DEFAULT_SAMPLE_TIME`
        :math:`T_s` of the record, s.
    input_time_constant : float or None, default 0
        A fixed :math:`\\tau \\ge 0` (s) of the input lag (0: none, the model of S then G), or
        None to search it.
    time_constant_range : (float, float), optional
        With ``input_time_constant=None``: the search interval ``0 <= low < high`` of
        :math:`\\tau` (s), by default ``(0, D/100)`` with ``D`` the window's duration.
    static_rows : slice, optional
        The samples of the record ``base`` is fitted to from rest (e.g. ``slice(0, n, 4)``:
        every 4th of the first n); by default the window's slowest rate segment (its loops'
        half-periods :data:`~hystcomp.identification.cross_validation.RATE_RATIO` or more
        longer than the others', reversals of
        :data:`~hystcomp.identification.cross_validation.MIN_BLOCK_RANGE` of the input range;
        steps and holds have no rate) with the record before it as history, on every
        stride-th sample (the largest stride keeping
        :data:`~hystcomp.identification.cross_validation.SCORING_HALF_PERIOD` samples in its
        half-period), or the window when the record has one rate. Ignored with ``static``.
    start, stop : int
        Fit window (the model runs from rest at sample 0).
    max_radius, max_zero_radius : float in (0, 1), default 0.9999, 0.99
        Largest pole and zero modulus of a trial (as in :func:`fit_hammerstein`).
    iterations : int, default 100
        Most residual evaluations of the refinement.
    tolerance : float, default 1e-10
        ``ftol`` and ``xtol`` of the refinement.
    check : bool, default True
        :func:`~hystcomp.identification.checks.check_fit` on the record (without the
        compensator on the measured output, as for :func:`fit_hammerstein`).
    input_unit, output_unit : str

    Returns
    -------
    FitResult
        ``settings`` has the static family, the orders, ``input_time_constant`` (the
        result's) and ``time_constant_range`` (None for a fixed one), the start's and the
        fit's RMSE over the fitted rows, the evaluations of G's refinement (summed over the
        time constants tried, ``time_constants`` of them), ``pole_radius`` and
        ``zero_radius``.

    Raises
    ------
    ValidationError
        A bad option, an unknown or unsuitable ``base``, a window shorter than the orders,
        or an ARX start without positive static gain.
    """
    from ..model_registry import family
    from ..models import StaticHammersteinModel
    from ..models.hammerstein import _static_family

    owner = "fit_static_hammerstein"
    t0 = time.perf_counter()
    us, ys, k0, k1, kf, history = _record(u, y, start, stop, owner)
    ts = as_float(sample_time, "sample_time", owner, low=0.0, low_open=True)
    size = as_int(static_size, "static_size", owner, low=1)
    n_a = as_int(na, "na", owner, low=0)
    n_b = as_int(nb, "nb", owner, low=1)
    radius = as_float(max_radius, "max_radius", owner, low=0.0, high=1.0, low_open=True,
                      high_open=True)
    zero_radius = as_float(max_zero_radius, "max_zero_radius", owner, low=0.0, high=1.0,
                           low_open=True, high_open=True)
    n_iter = as_int(iterations, "iterations", owner, low=1)
    tol = as_float(tolerance, "tolerance", owner, low=0.0, low_open=True)
    check_determined(k1 - kf - max(n_a, n_b - 1), n_a + n_b - 1, owner)
    if input_time_constant is not None:
        taus = [as_float(input_time_constant, "input_time_constant", owner, low=0.0)]
        tau_range = None
    else:
        tau_range = (_search_range(time_constant_range, "time_constant_range", owner)
                     if time_constant_range is not None else (0.0, 0.01 * (k1 - k0) * ts))
        taus = time_constant_grid(tau_range, ts)
    if static is None:
        fam = family(base)
        if fam.role != "forward" or "timed" in fam.tags or fam.inverse == "none":
            raise ValidationError(f"base of {owner} must be a rate-independent forward family "
                                  f"with an inverse; got {base!r}")
        if static_rows is not None and not isinstance(static_rows, slice):
            raise TypeError(f"static_rows of {owner} must be a slice; got "
                            f"{type(static_rows).__name__}")
        if static_rows is not None and us[static_rows].size < 2:
            raise ValidationError(f"static_rows of {owner} must select at least 2 samples of "
                                  f"the {us.size}-sample record; got {static_rows!r}")
        if static_rows is None:
            s0, s1, st = _slowest_segment(us, k0, k1)
    else:
        fam = _static_family(static, owner)
    fits: dict[float, tuple[float, dict]] = {}

    def fit_at(tau: float) -> tuple[float, dict]:
        """The squared output error and the parts of the fit with the input lag ``tau``."""
        from scipy.signal import lfilter

        if tau in fits:
            return fits[tau]
        lam = lag_pole(tau, ts)
        x = lfilter([1.0 - lam], [1.0, -lam], us) if lam > 0 else us
        if static is not None:
            s = static
        else:   # on the slowest segment (every st-th sample, its history before it) or on
            # static_rows; in a search unchecked (the result is checked as a whole, and S's
            # check runs its inverse)
            fit_on = ((x[::st], ys[::st], {"start": -(-s0 // st), "stop": -(-s1 // st)})
                      if static_rows is None else (x[static_rows], ys[static_rows], {}))
            s = fam.fit_model(fit_on[0], fit_on[1], **fit_on[2], **{fam.size: size},
                              input_unit=input_unit, output_unit=output_unit,
                              **({"check": False} if len(taus) > 1 else {})).model
        with warnings.catch_warnings():
            # S fitted on static_rows meets the rest of the record: at an edge of its range
            # it holds the edge's value, and the output error scores that
            warnings.simplefilter("ignore", RangeWarning)
            v = s(x)
        c = float(v[kf])
        w, target = v - c, ys - c
        try:
            a0, b0, gain = _arx_start(w, target, n_a, n_b, kf, k1, radius, owner,
                                      "the static model")
        except ValidationError as exc:   # in a search: this lag ranks last
            if len(taus) == 1:
                raise
            fits[tau] = (math.inf, {"refused": exc, "evaluations": 0})
            return fits[tau]
        x0 = np.concatenate((a0, b0[1:] / gain))
        problem = _DynamicsError(w, target, slice(kf, k1), n_a, radius, zero_radius)
        if not _feasible(*problem.parts(x0), radius, zero_radius):  # no zeros: feasible
            x0[n_a:] = 0.0
        if x0.size:
            with threadpool_limits(1, user_api="blas"):
                fit = least_squares(problem.residual, x0, jac=problem.jacobian, method="trf",
                                    x_scale="jac", ftol=tol, xtol=tol, max_nfev=n_iter)
            theta, evaluations = fit.x, int(fit.nfev)
        else:
            theta, evaluations = x0, 0
        rms = problem.rmse(theta)
        fits[tau] = (rms ** 2, {"static": s, "parts": problem.parts(theta), "offset": c,
                                "tau": tau, "start_rmse": problem.rmse(x0), "fit_rmse": rms,
                                "evaluations": evaluations})
        return fits[tau]

    if len(taus) == 1:
        _, best = fit_at(taus[0])
    else:
        _, best = search_time_constant(taus, fit_at, lambda tau, _: fit_at(tau))
        if "refused" in best:
            raise best["refused"]
    a, b = best["parts"]
    model = StaticHammersteinModel(best["static"], a, b, ts, best["offset"],
                                   input_time_constant=best["tau"], input_unit=input_unit,
                                   output_unit=output_unit)
    settings = {"model": "hammerstein-static", "static": fam.name, "na": n_a, "nb": n_b,
                "sample_time": ts, "input_time_constant": best["tau"],
                "time_constant_range": None if tau_range is None else list(tau_range),
                "time_constants": len(fits), "max_radius": radius,
                "max_zero_radius": zero_radius, "start_rmse": best["start_rmse"],
                "fit_rmse": best["fit_rmse"],
                "evaluations": sum(f[1]["evaluations"] for f in fits.values()),
                "pole_radius": model.pole_radius, "zero_radius": model.zero_radius}
    if check:
        model.inverse()   # InversionError if not compensable (not expected: kept feasible)
    return _result(model, us, ys, k0, k1, kf, history, settings, t0, check, inverse=False)
