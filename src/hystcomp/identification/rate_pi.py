"""Fit of the rate-dependent PI model (:class:`~hystcomp.models.RatePIModel`, theory §16).

.. math::

    y(k) = p_0 u(k) + \\sum_i p_i F_{r_i + \\beta|\\dot u(k)|}[u](k) + c

is linear in :math:`\\theta = (p_0, p_1..p_n, c)` for a fixed :math:`\\beta`: the regressors
are the rate-dependent plays run over the record. Each :math:`\\beta` is therefore one
constrained least-squares fit (:func:`~hystcomp.identification.fit_model`) keeping the model
invertible (:meth:`RatePIModel.check_invertible`): every slope of the one-step map,
:math:`\\kappa p_0 + (1-\\kappa)P_j` and :math:`(1+\\kappa)P_j - \\kappa p_0` with
:math:`\\kappa = \\beta/T_s`, at least :math:`\\varepsilon R_y/R_u` (as
:func:`~hystcomp.identification.fit_pi` bounds :math:`P_j`); for :math:`\\kappa > 1` also
:math:`p_0 \\ge \\varepsilon R_y/R_u` with every :math:`p_i \\ge 0` (the other invertible
set, which does not bound :math:`P_j` from above), keeping the better of the two fits.
:math:`\\beta` minimises the window's squared error by a bounded scalar search
(``scipy.optimize.minimize_scalar``) over ``rate_range``; the lower end (by default 0, the
classical PI) is evaluated too and kept when it is better (:ref:`theory §16 <theory-16>`). A
record at two or more rates is what makes :math:`\\beta` identifiable.

With the rate low-passed (:math:`v(k) = a v(k-1) + (1-a)|\\dot u(k)|`, thresholds
:math:`r_i + \\beta v(k)`) the weights are linear given :math:`(\\beta, \\tau)`: with
``rate_time_constant=None`` the search for :math:`\\beta` (to :data:`GRID_TOLERANCE`) runs at
each time constant of a log-spaced grid over ``time_constant_range`` (and at :math:`\\tau = 0`),
then a bounded search of :math:`\\ln\\tau` between the best grid value's neighbours, each
with the search for :math:`\\beta` near the grid's best to ``tolerance``, refines it.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import minimize_scalar

from .._kernels import models as _k
from .._validation import as_float, as_int, as_range, as_thresholds
from ..errors import ValidationError
from ..models import RatePIModel
from ..models.rate_pi import rate_filter
from ..plants import DEFAULT_SAMPLE_TIME
from .estimators import BoundedLS, ConstrainedLS
from .families import _record, _result
from .fit import REGULARIZATION, FitResult, check_determined, fit_model, threshold_grid

__all__ = ["fit_rate_pi", "rate_weight_bound", "time_constant_grid", "search_time_constant",
           "TIME_CONSTANT_GRID", "TIME_CONSTANT_TOLERANCE", "GRID_TOLERANCE"]

#: Log-spaced values of the rate's time constant the search of :func:`fit_rate_pi` tries first.
TIME_CONSTANT_GRID = 8
#: Absolute tolerance of the refinement of :math:`\\ln\\tau` (1 %).
TIME_CONSTANT_TOLERANCE = 0.01
#: Tolerance of the search for :math:`\\beta` at the grid's time constants, as a fraction of
#: ``rate_range`` (``tolerance`` applies in the refinement).
GRID_TOLERANCE = 0.01


def time_constant_grid(tau_range: tuple[float, float], sample_time: float) -> list[float]:
    """The first values of a time-constant search over ``tau_range``: 0 when the range starts
    there, then :data:`TIME_CONSTANT_GRID` log-spaced values from ``max(low, T_s/10)`` to
    ``high`` (none when that is empty).

    Examples
    --------
    >>> [f"{t:g}" for t in time_constant_grid((0.0, 1e-3), 1e-4)][:3]
    ['0', '1e-05', '1.9307e-05']
    """
    lo = max(tau_range[0], 0.1 * sample_time)
    return ([0.0] if tau_range[0] == 0 else []) + list(
        np.geomspace(lo, tau_range[1], TIME_CONSTANT_GRID) if lo < tau_range[1] else [])


#: The cost a refused time constant (cost ``inf``) takes inside the bounded search: it ranks
#: last there without infinite arithmetic in Brent's parabolic steps (NaN warnings).
REFUSED_COST = 1e100


def search_time_constant(taus: list[float], coarse, refine):
    """The best ``(cost, fit)`` of a time constant searched on the grid ``taus``: ``coarse(tau)``
    at each, then ``refine(tau, best_coarse)`` at the best grid value and, when it is positive,
    along a bounded search of :math:`\\ln\\tau` between its positive neighbours to
    :data:`TIME_CONSTANT_TOLERANCE` (``minimize_scalar``), the lower refined cost kept. Both
    callables return ``(cost, fit)`` (cost ``inf`` for a refused fit); ``refine`` is called once
    per time constant."""
    grid = [coarse(tau) for tau in taus]
    best = int(np.argmin([g[0] for g in grid]))
    refined: dict[float, tuple] = {}

    def fine(tau: float):
        if tau not in refined:
            refined[tau] = refine(tau, grid[best])
        return refined[tau]

    logs = [i for i, tau in enumerate(taus) if tau > 0]
    candidates = [fine(taus[best])]
    if taus[best] > 0 and len(logs) > 1:
        i = logs.index(best)
        found = minimize_scalar(lambda t: min(fine(math.exp(t))[0], REFUSED_COST),
                                method="bounded",
                                bounds=(math.log(taus[logs[max(i - 1, 0)]]),
                                        math.log(taus[logs[min(i + 1, len(logs) - 1)]])),
                                options={"xatol": TIME_CONSTANT_TOLERANCE})
        candidates.append(fine(math.exp(float(found.x))))
    return min(candidates, key=lambda f: f[0])


def _search_range(value, name: str, owner: str) -> tuple[float, float]:
    """A search interval ``0 <= low < high`` (finite), validated."""
    lo, hi = as_range(value, name, owner, finite=True)
    if lo < 0:
        raise ValidationError(f"{name} of {owner} must start at >= 0 (s); got ({lo!r}, {hi!r})")
    return lo, hi


def rate_weight_bound(u, sample_time: float, rate_time_constant: float = 0.0) -> float:
    """The default upper end of the search for :math:`\\beta`: the input range over the
    largest (low-passed) rate of ``u`` (s).

    .. math:: \\beta_{\\max} = \\frac{\\max u - \\min u}{\\max_k v(k)},\\qquad
        v(k) = a\\,v(k-1) + (1 - a)\\,\\frac{|u(k) - u(k-1)|}{T_s}

    with :math:`a = e^{-T_s/\\tau}` (:func:`~hystcomp.models.rate_pi.rate_filter`; 0 for
    :math:`\\tau = 0`, the fastest backward-difference rate). At :math:`\\beta_{\\max}` the
    fastest sample widens every threshold by the whole input range, which freezes every play
    there.

    Examples
    --------
    >>> rate_weight_bound([0.0, 0.5, 2.0], 0.1)
    0.13333333333333333
    >>> rate_weight_bound([0.0, 0.0, 1.0, 1.0], 1.0, 1 / np.log(2))   # v = 0, 0.5, 0.25
    2.0
    """
    us = np.asarray(u, dtype=np.float64)
    steps = np.abs(np.diff(us))
    if not (steps.size and np.max(steps) > 0):
        raise ValidationError(f"u of rate_weight_bound must move between samples; got the "
                              f"constant {float(us[0])!r}")
    a = rate_filter(1.0, rate_time_constant, sample_time)[0]
    if a > 0:
        from scipy.signal import lfilter   # on use: scipy.signal costs every import 0.2 s

        steps = lfilter([1.0 - a], [1.0, -a], steps)
    return float(np.ptp(us)) * sample_time / float(np.max(steps))


class _WeightsGivenRate:
    """The linear structure for a fixed :math:`(\\beta, \\tau)`: rows
    :math:`[u(k), F_{r_i(k)}[u](k), 1]` on ``[p0, p_1..p_n, c]``, the thresholds
    :math:`r_i(k) = r_i + \\beta v(k)` widened as the model widens them
    (:func:`~hystcomp._kernels.models.rate_play_bank_run`)."""

    def __init__(self, thresholds: np.ndarray, rate_weight: float, rate_time_constant: float,
                 sample_time: float, input_unit: str, output_unit: str) -> None:
        self.thresholds = thresholds
        self.rate_weight = rate_weight
        self.rate_time_constant = rate_time_constant
        self.sample_time = sample_time
        self.a, self.kappa = rate_filter(rate_weight, rate_time_constant, sample_time)
        self.units = {"input_unit": input_unit, "output_unit": output_unit}

    def regressors(self, x, start: int = 0, stop: int | None = None) -> np.ndarray:
        n = self.thresholds.size
        plays = np.empty((x.size, n))
        _k.rate_play_bank_run(x, self.thresholds, self.kappa, self.a, np.zeros(n), 0.0, 0.0,
                              plays)
        return np.column_stack((x, plays, np.ones(x.size)))[start:stop]

    def from_params(self, theta) -> RatePIModel:
        return RatePIModel(float(theta[0]), self.thresholds, theta[1:-1], self.rate_weight,
                           self.sample_time, float(theta[-1]),
                           rate_time_constant=self.rate_time_constant, **self.units)

    def invertible_estimators(self, floor: float) -> list[ConstrainedLS | BoundedLS]:
        """The estimators of an invertible fit (module docstring): :class:`ConstrainedLS`
        with both slope forms :math:`\\ge` ``floor`` (one form for :math:`\\kappa = 0`, where
        they coincide), and for :math:`\\kappa > 1`, where that set is no longer the only
        one, also :class:`BoundedLS` with :math:`p_0 \\ge` ``floor`` and :math:`p_i \\ge 0`
        (exactly, as :meth:`RatePIModel.check_invertible` asks), the offset free."""
        n, k = self.thresholds.size, self.kappa
        cumulative = np.tril(np.ones((n + 1, n + 2)))   # row j: P_j = p0 + p_1 + .. + p_j
        cumulative[:, -1] = 0.0
        e0 = np.zeros(n + 2)
        e0[0] = 1.0
        forms = [k * e0 + (1.0 - k) * cumulative]
        if k > 0.0:
            forms.append((1.0 + k) * cumulative - k * e0)
        A = np.vstack(forms)
        estimators = [ConstrainedLS((A, np.full(A.shape[0], float(floor))))]
        if k > 1.0:
            estimators.append(BoundedLS(lower=np.concatenate(([floor], np.zeros(n + 1))),
                                        free=(-1,)))
        return estimators


def fit_rate_pi(u, y, *, n_operators: int = 20, thresholds=None,
                sample_time: float = DEFAULT_SAMPLE_TIME, rate_weight: float | None = None,
                rate_range=None, rate_time_constant: float | None = 0.0,
                time_constant_range=None, start: int = 0, stop: int | None = None,
                warmup: int = 0, min_slope: float = 1e-3, regularization: float = REGULARIZATION,
                tolerance: float = 1e-3, check: bool = True, input_unit: str = "",
                output_unit: str = "") -> FitResult:
    """Fit a :class:`~hystcomp.models.RatePIModel`: constrained least squares for the weights,
    a bounded scalar search for :math:`\\beta` given the rate's time constant :math:`\\tau`,
    and a search for :math:`\\tau` (module docstring).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Actuator input and measured output, sampled at ``sample_time``; best a record at
        several rates.
    n_operators : int, default 20
        Plays, on :func:`~hystcomp.identification.threshold_grid` of ``u`` over the window
        (ignored when ``thresholds`` is given).
    thresholds : array_like, optional
        Explicit thresholds at rest :math:`r_i`.
    sample_time : float, default :data:`hystcomp.plants.DEFAULT_SAMPLE_TIME`
        :math:`T_s` of the record, s (``hystcomp identify`` passes the record's).
    rate_weight : float, optional
        A fixed :math:`\\beta \\ge 0` (s): no search.
    rate_range : (float, float), optional
        The search interval of :math:`\\beta` (s), ``0 <= low < high``; default
        ``(0, rate_weight_bound(u over the window, sample_time, tau))`` at each :math:`\\tau`.
    rate_time_constant : float or None, default 0
        A fixed :math:`\\tau \\ge 0` (s) of the rate's low-pass (0: the sampled rate
        unfiltered); None searches it over ``time_constant_range`` (the ``rate-pi-lp``
        family).
    time_constant_range : (float, float), optional
        With ``rate_time_constant=None``: the search interval of :math:`\\tau` (s),
        ``0 <= low < high``; default ``(0, D/10)``
        with ``D`` the window's duration. Searched on a grid of :data:`TIME_CONSTANT_GRID`
        log-spaced values from ``max(low, T_s/10)`` (and ``low`` itself when it is 0), then
        refined between the best value's neighbours to :data:`TIME_CONSTANT_TOLERANCE`.
    start, stop : int
        Fit window (the plays run from rest at sample 0).
    warmup : int, default 0
        The first ``warmup`` samples of the window drive the plays but are not fitted
        (``0 <= warmup <= stop - start - 2``). The fit does not estimate a history: a
        played-in prefix of turning points would be read as jumps, i.e. as rates.
    min_slope : float in (0, 1], default 1e-3
        :math:`\\varepsilon` of the invertibility constraints, relative to the window's secant
        slope :math:`R_y/R_u`.
    regularization : float, default :data:`~hystcomp.identification.REGULARIZATION`
        Relative ridge of the play weights.
    tolerance : float in (0, 1), default 1e-3
        Absolute tolerance of the search, as a fraction of the width of ``rate_range``.
    check : bool, default True
        :func:`~hystcomp.identification.checks.check_fit` on the whole record (the output and
        the compensator's command in range).
    input_unit, output_unit : str

    Returns
    -------
    FitResult
        ``settings`` has ``rate_weight``, ``rate_time_constant``, ``kappa``, ``rate_range``
        (of the result's :math:`\\tau`), ``time_constant_range`` (None for a fixed one), the
        number of fits the search ran (``evaluations``) and the fitted rows' RMSE at the lower
        end of ``rate_range`` (``static_rmse``, the classical PI for the default range; None
        for a fixed ``rate_weight``) and at the result (``rmse``).
    """
    owner = "fit_rate_pi"
    t0 = time.perf_counter()
    if isinstance(warmup, bool) or not isinstance(warmup, (int, np.integer)):
        raise ValidationError(f"warmup of {owner} must be an int >= 0 (no history estimate: "
                              f"its jumps would be read as rates); got {warmup!r}")
    us, ys, k0, k1, kf, history = _record(u, y, start, stop, owner, warmup=int(warmup))
    ts = as_float(sample_time, "sample_time", owner, low=0.0, low_open=True)
    n = as_int(n_operators, "n_operators", owner, low=1)
    eps = as_float(min_slope, "min_slope", owner, low=0.0, high=1.0, low_open=True)
    rho = as_float(regularization, "regularization", owner, low=0.0)
    tol = as_float(tolerance, "tolerance", owner, low=0.0, high=1.0, low_open=True,
                   high_open=True)
    window = us[k0:k1]
    beta_range = None if rate_range is None else _search_range(rate_range, "rate_range", owner)
    fixed = (None if rate_weight is None
             else as_float(rate_weight, "rate_weight", owner, low=0.0))
    if rate_time_constant is not None:
        taus = [as_float(rate_time_constant, "rate_time_constant", owner, low=0.0)]
        tau_range = None
    else:
        tau_range = (_search_range(time_constant_range, "time_constant_range", owner)
                     if time_constant_range is not None
                     else (0.0, 0.1 * (k1 - k0) * ts))
        taus = time_constant_grid(tau_range, ts)
    r = (threshold_grid(window, n) if thresholds is None
         else as_thresholds(thresholds, "thresholds", owner))
    check_determined(k1 - kf, r.size + 2, owner)
    floor = eps * float(np.ptp(ys[kf:k1])) / float(np.ptp(window))
    ridge = np.concatenate(([0.0], np.full(r.size, rho), [0.0])) if rho > 0 else None
    fits: dict[tuple[float, float], tuple[float, RatePIModel]] = {}

    def fit_at(beta: float, tau: float) -> tuple[float, RatePIModel]:
        key = (beta, tau if beta > 0 else 0.0)    # no widening: every tau is the same model
        if key not in fits:
            structure = _WeightsGivenRate(r, *key, ts, input_unit, output_unit)
            fits[key] = min(
                ((float(np.sum((m(us)[kf:k1] - ys[kf:k1]) ** 2)), m)
                 for m, _ in (fit_model(structure, us, ys, est, start=kf, stop=k1, ridge=ridge)
                              for est in structure.invertible_estimators(floor))),
                key=lambda f: f[0])
        return fits[key]

    def range_at(tau: float) -> tuple[float, float]:
        return beta_range or (0.0, rate_weight_bound(window, ts, tau))

    def best_at(tau: float, coarse: bool = False,
                near: float | None = None) -> tuple[float, RatePIModel]:
        """The fit of the best beta at this tau (the search's lower end kept when better):
        over the whole range to ``tolerance`` of it (``coarse``: to ``GRID_TOLERANCE``), or
        between ``near / 3`` and ``3 near`` (the best beta of a neighbouring tau)."""
        if fixed is not None:
            return fit_at(fixed, tau)
        lo, hi = range_at(tau)
        a, b = lo, hi
        if near is not None and near > lo:
            a, b = max(lo, near / 3), min(hi, 3 * near)
        xtol = (max(tol, GRID_TOLERANCE) if coarse else tol) * (hi - lo)
        found = minimize_scalar(lambda v: fit_at(float(v), tau)[0], bounds=(a, b),
                                method="bounded", options={"xatol": xtol})
        return min((fit_at(lo, tau), fit_at(float(found.x), tau)), key=lambda f: f[0])

    # the lower end of rate_range at the first tau (the classical PI by default: beta = 0)
    static = None if fixed is not None else fit_at(range_at(taus[0])[0], taus[0])[0]
    if len(taus) == 1:
        sse, model = best_at(taus[0])
    else:   # a coarse grid, then ln(tau) refined between the best's neighbours, each beta
        # searched near the grid's best
        sse, model = search_time_constant(
            taus, lambda tau: best_at(tau, coarse=True),
            lambda tau, grid_best: best_at(tau, near=grid_best[1].rate_weight))
    rows = k1 - kf
    settings = {"model": "rate-pi", "n_operators": int(r.size), "sample_time": ts,
                "rate_weight": model.rate_weight,
                "rate_time_constant": model.rate_time_constant, "kappa": model.kappa,
                "rate_range": None if fixed is not None else list(range_at(
                    model.rate_time_constant)),
                "time_constant_range": None if tau_range is None else list(tau_range),
                "evaluations": len(fits),
                "static_rmse": None if static is None else float(np.sqrt(static / rows)),
                "rmse": float(np.sqrt(sse / rows)), "min_slope": eps,
                "regularization": rho}
    return _result(model, us, ys, k0, k1, kf, history, settings, t0, check)
