"""A robust global tuner: restarted PSO over the whole bounds (log-warped and linear restarts in
turn), then a local polish."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.optimize import minimize

from .._validation import as_float, as_int
from . import _swarm
from .pso import pso
from .result import TuningResult

__all__ = ["robust"]

Objective = Callable[[np.ndarray], np.ndarray]

#: A non-negative dimension whose bounds have high >= this ratio times low (or low = 0) is
#: searched on the log-warped scale.
SPAN_RATIO = 100.0


def _warp(low: np.ndarray, high: np.ndarray, decades: float):
    """``(to_x, to_s)``: the map from the unit cube to the bounds and its inverse.

    Dimension j is log-warped when ``low_j >= 0`` and (``low_j = 0`` or
    ``high_j >= SPAN_RATIO low_j``):
    ``x = low + (high - low) (10^(D s) - 1) / (10^D - 1)`` with ``D = decades``, so equal steps
    in ``s`` cover each decade below ``high`` alike and ``s = 0`` is ``low`` exactly (a zero
    gain stays reachable); the other dimensions are linear, ``x = low + (high - low) s``.
    """
    warped = (low >= 0.0) & ((low == 0.0) | (high >= SPAN_RATIO * low))
    width = high - low
    span = 10.0 ** decades - 1.0

    def to_x(s: np.ndarray) -> np.ndarray:
        s = np.clip(s, 0.0, 1.0)
        lin = low + width * s
        log = low + width * (10.0 ** (decades * s) - 1.0) / span
        return np.where(warped, log, lin)

    def to_s(x: np.ndarray) -> np.ndarray:
        frac = (np.asarray(x, dtype=np.float64) - low) / width
        log = np.log10(1.0 + span * np.clip(frac, 0.0, 1.0)) / decades
        return np.where(warped, log, frac)

    return to_x, to_s


def _linear(low: np.ndarray, high: np.ndarray):
    """``(to_x, to_s)`` of the linear map ``x = low + (high - low) s`` of the unit cube."""
    width = high - low

    def to_x(s: np.ndarray) -> np.ndarray:
        return low + width * np.clip(s, 0.0, 1.0)

    def to_s(x: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(x, dtype=np.float64) - low) / width, 0.0, 1.0)

    return to_x, to_s


def robust(objective: Objective, x0: Any, bounds: Any, n_particles: int = 8,
           max_iter: int = 50, *, restarts: int = 5, decades: float = 4.0,
           polish_evals: int = 150, seed: int | np.random.Generator | None = None,
           callback: Callable[[TuningResult], Any] | None = None,
           selection: Objective | None = None) -> TuningResult:
    """Minimise ``objective`` over the whole bounds: restarted PSO, then Nelder-Mead.

    1. Each restart searches the unit cube ``s in [0, 1]^d`` mapped to the bounds. Restarts
       0, 2, 4, ... use the log-warped map in the dimensions whose bounds span decades (see
       :func:`_warp`; e.g. Ki in [0, 2000] and Kd in [0, 2e-3]), so small gains are sampled
       as densely as large ones; restarts 1, 3, ... use the linear map
       ``x = low + (high - low) s``, which samples the top decade ten times more densely.
    2. ``restarts`` independent classical PSO runs (:func:`~hystcomp.tuning.pso`, ``N``
       particles, ``max_iter`` iterations each), every swarm uniform over the whole cube (no
       start point), from independent streams of ``seed``.
    3. A bounded Nelder-Mead polish (:func:`scipy.optimize.minimize`, at most
       ``polish_evals`` evaluations) from the best of the restarts' best positions and
       ``x0``, in the map of the restart that found it; its result is kept when it is better.
    4. With a ``selection`` objective (an independent estimate of the same cost, e.g. the
       closed loop averaged over other noise realisations,
       ``closed_loop_objective(..., noise_realisations=64, noise_seed=1)``), the candidates
       (every restart's best and final positions, and ``x0``) are ranked on ``selection``
       instead of ``objective``: the polish starts from the best of them on ``selection``, and
       its result is kept only when it is also better on ``selection``. A cost that depends on
       one noise realisation rewards gains that fit that realisation (on the MSMA the gains
       of lowest cost on the tuning noise are worse than others on fresh noise:
       ``examples/compare_tuners.py`` prints both); ranking on other realisations removes that
       selection bias.

    Budget: ``restarts * N * (max_iter + 1) + 1 + polish_evals`` evaluations at most (2191
    with the defaults, 3.6 times the paper's crossover PSO).

    Parameters
    ----------
    objective : callable
        ``f(positions (m, d)) -> costs (m,)``, as for :func:`~hystcomp.tuning.pso`.
    x0 : array_like, shape (d,), or None
        A known good position (the hand-tuned gains): evaluated and taken as the polish start
        when it beats the swarms; it does not seed them.
    bounds : sequence of (low, high)
        The search box.
    n_particles, max_iter : int, defaults 8 and 50
        Size and iterations of each restart's swarm.
    restarts : int, default 5
        Independent swarms (>= 1).
    decades : float, default 4
        Decades covered by a warped dimension below its upper bound (> 0).
    polish_evals : int, default 150
        Evaluation budget of the local polish (0: no polish).
    seed : int, Generator or None
        Seeds every restart (``numpy.random.default_rng(seed).spawn``) and nothing else.
    callback : callable, optional
        Called after each restart with its :class:`TuningResult` (in cube coordinates mapped
        back to the bounds).
    selection : callable, optional
        ``f(positions (m, d)) -> costs (m,)``: ranks the candidates and judges the polish
        (step 4); None ranks on ``objective``. At most ``restarts * (N + 1) + 3`` rows.

    Returns
    -------
    TuningResult
        ``method = "robust"``; ``best_history`` runs over the restarts' iterations, then one
        entry for the polish; ``positions``/``costs`` are the last swarm's. ``fun`` is the
        ``objective`` cost of ``x`` (with ``selection``, ``x`` is not always the position of
        lowest ``objective`` cost).

    References
    ----------
    J. A. Nelder and R. Mead, Comput. J. 7(4), 1965 (the polish); restarts as in IPOP-type
    strategies (A. Auger and N. Hansen, CEC 2005).
    """
    owner = "robust"
    low, high = _swarm.check_bounds(bounds, owner)
    restarts = as_int(restarts, "restarts", owner, low=1)
    polish_evals = as_int(polish_evals, "polish_evals", owner, low=0)
    decades = as_float(decades, "decades", owner, low=0.0, low_open=True)
    for label, fn in (("objective", objective), ("selection", selection)):
        if not callable(fn) and not (label == "selection" and fn is None):
            raise TypeError(f"{label} of {owner} must be callable; got {type(fn).__name__}")
    maps = (_warp(low, high, decades), _linear(low, high))
    nfev = [0]

    def on_cube(to_x):
        def cube_objective(s: np.ndarray) -> np.ndarray:
            nfev[0] += s.shape[0]
            costs = np.asarray(objective(to_x(s)), dtype=np.float64)
            return np.where(np.isnan(costs), np.inf, costs)

        return cube_objective

    unit = [(0.0, 1.0)] * low.size
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    best_hist: list[float] = []
    mean_hist: list[float] = []
    runs = []
    for i, child in enumerate(rng.spawn(restarts)):
        to_x = maps[i % 2][0]
        res = pso(on_cube(to_x), None, unit, n_particles, max_iter, seed=child)
        runs.append((res, maps[i % 2]))
        best_hist.extend(res.best_history.tolist())
        mean_hist.extend(res.mean_history.tolist())
        if callback is not None:
            callback(_mapped(res, to_x))
    message = f"{restarts} restarts of {max_iter} iterations (log-warped and linear in turn)"
    if selection is None:
        best_run, (to_x, to_s) = min(runs, key=lambda run: run[0].fun)
        s_best, f_best = best_run.x, best_run.fun
        cube_objective = on_cube(to_x)
        if x0 is not None:
            x0 = np.clip(np.asarray(x0, dtype=np.float64), low, high)
            f0 = float(cube_objective(to_s(x0)[None, :])[0])
            if f0 < f_best:
                s_best, f_best = to_s(x0), f0
        better = None
    else:
        s_best, (to_x, _), g_best = _select(selection, runs, x0, low, high)
        cube_objective = on_cube(to_x)
        f_best = float(cube_objective(s_best[None, :])[0])
        message += ", candidates ranked on the selection objective"

        def better(s_new: np.ndarray) -> bool:
            """Whether ``s_new`` beats the selected candidate on ``selection`` too."""
            return float(np.asarray(selection(to_x(s_new)[None, :]), dtype=np.float64)[0]) \
                < g_best
    if polish_evals and np.isfinite(f_best):
        opt = minimize(lambda s: float(cube_objective(s[None, :])[0]), s_best,
                       method="Nelder-Mead", bounds=unit,
                       options={"maxfev": polish_evals, "xatol": 1e-6, "fatol": 0.0,
                                "initial_simplex": _simplex(s_best)})
        s_opt = np.clip(opt.x, 0.0, 1.0)
        if opt.fun < f_best and (better is None or better(s_opt)):
            s_best, f_best = s_opt, float(opt.fun)
        message += f", Nelder-Mead polish ({opt.nfev} evaluations)"
    best_hist.append(f_best)
    mean_hist.append(np.nan)
    best = np.minimum.accumulate(np.array(best_hist))
    last, (last_to_x, _) = runs[-1]
    return TuningResult(x=to_x(s_best), fun=float(f_best), nit=best.size - 1, nfev=nfev[0],
                        best_history=best, mean_history=np.array(mean_hist),
                        positions=last_to_x(last.positions), costs=last.costs.copy(),
                        method="robust", success=bool(np.isfinite(f_best)), message=message)


def _select(selection: Objective, runs: list, x0: Any, low: np.ndarray, high: np.ndarray):
    """``(s, (to_x, to_s), cost)``: the candidate of lowest ``selection`` cost among every
    restart's best and final positions and ``x0``, in the cube of the restart it came from
    (``x0`` in the first restart's map), with that cost. One ``selection`` call for all."""
    cubes, maps = [], []
    for res, cube_map in runs:
        cubes.extend([res.x, *res.positions])
        maps.extend([cube_map] * (1 + len(res.positions)))
    if x0 is not None:
        first = runs[0][1]
        cubes.append(first[1](np.clip(np.asarray(x0, dtype=np.float64), low, high)))
        maps.append(first)
    rows = np.array([m[0](c) for c, m in zip(cubes, maps)])
    costs = np.asarray(selection(rows), dtype=np.float64)
    costs = np.where(np.isnan(costs), np.inf, costs)
    i = int(np.argmin(costs))
    return np.clip(cubes[i], 0.0, 1.0), maps[i], float(costs[i])


def _simplex(s: np.ndarray, step: float = 0.05) -> np.ndarray:
    """A start simplex around ``s`` inside the unit cube (each vertex moves one coordinate by
    ``step``, inwards)."""
    d = s.size
    simplex = np.repeat(s[None, :], d + 1, axis=0)
    for j in range(d):
        simplex[j + 1, j] += step if s[j] + step <= 1.0 else -step
    return simplex


def _mapped(res: TuningResult, to_x) -> TuningResult:
    """A restart's result with its positions mapped from the cube to the bounds."""
    return TuningResult(x=to_x(res.x), fun=res.fun, nit=res.nit, nfev=res.nfev,
                        best_history=res.best_history, mean_history=res.mean_history,
                        positions=to_x(res.positions), costs=res.costs, method="robust",
                        success=res.success, message=res.message)
