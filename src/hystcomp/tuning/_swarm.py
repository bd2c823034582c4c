"""Pieces shared by the classical and the crossover particle swarm optimisers.

Argument checking, the swarm initialisation around given gains, the counted and sanitised
objective call, the inertia-weight velocity/position update with velocity clamping and bounds
handling, the personal/global best update, the main loop and the result assembly are written
once here; :mod:`.pso` and :mod:`.crossover_pso` differ only in the step run before the
velocity update (none, or the paper's sort/crossover/selection step).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_float, as_int, as_matrix, as_vector
from ..errors import ShapeError, ValidationError
from .result import TuningResult

#: Objective vectorised over particles: positions (m, d) -> costs (m,).
Objective = Callable[[np.ndarray], Any]

# Constriction coefficients of Clerc & Kennedy (2002): chi = 0.7298, c1 = c2 = chi * 2.05.
DEFAULT_W = 0.7298
DEFAULT_C = 1.49618
DEFAULT_INIT_SPREAD = 0.1
DEFAULT_VMAX = 0.2
# A component that hits a bound bounces back with its velocity reversed and scaled by this.
WALL_DAMPING = 0.5


@dataclass(frozen=True)
class _Config:
    """Checked arguments of one search."""

    owner: str
    objective: Objective
    x0: np.ndarray | None
    low: np.ndarray
    high: np.ndarray
    n_particles: int
    max_iter: int
    w: float
    c1: float
    c2: float
    init_spread: float
    vmax: np.ndarray  # absolute per-dimension velocity limit
    rng: np.random.Generator
    callback: Callable[[TuningResult], Any] | None

    @property
    def width(self) -> np.ndarray:
        return self.high - self.low


@dataclass
class _Swarm:
    """Mutable state of a swarm: positions, velocities, costs and the best positions."""

    x: np.ndarray        # (N, d) current positions
    v: np.ndarray        # (N, d) velocities
    f: np.ndarray        # (N,) costs of x
    pbest_x: np.ndarray  # (N, d) personal best positions
    pbest_f: np.ndarray  # (N,) personal best costs
    gbest_x: np.ndarray  # (d,) global best position
    gbest_f: float       # global best cost


def check_bounds(bounds: Any, owner: str) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(low, high)`` from ``bounds`` given as ``d`` pairs ``(low_j, high_j)``."""
    b = as_matrix(bounds, "bounds", owner, columns=2, index_format="[{i}][{j}]",
                  shape_rule="(d, 2), one (low, high) pair per dimension")
    bad = np.flatnonzero(b[:, 0] >= b[:, 1])
    if bad.size:
        j = int(bad[0])
        raise ValidationError(f"bounds of {owner} must satisfy low < high; got bounds[{j}] = "
                              f"({float(b[j, 0])!r}, {float(b[j, 1])!r})")
    return b[:, 0].copy(), b[:, 1].copy()


def check_args(owner: str, objective: Any, x0: Any, bounds: Any, n_particles: Any,
               max_iter: Any, w: Any, c1: Any, c2: Any, init_spread: Any, vmax: Any, seed: Any,
               callback: Any, *, even_particles: bool) -> _Config:
    """Validate the common arguments of both optimisers and build a :class:`_Config`."""
    if not callable(objective):
        raise ValidationError(f"objective of {owner} must be callable; got "
                              f"{type(objective).__name__}")
    if callback is not None and not callable(callback):
        raise ValidationError(f"callback of {owner} must be callable or None; got "
                              f"{type(callback).__name__}")
    low, high = check_bounds(bounds, owner)
    d = low.size
    if x0 is not None:
        x0 = as_vector(x0, "x0", owner)
        if x0.size != d:
            raise ShapeError(f"x0 of {owner} must have one entry per bound (d = {d}); got "
                             f"length {x0.size}")
        out = np.flatnonzero((x0 < low) | (x0 > high))
        if out.size:
            j = int(out[0])
            raise ValidationError(f"x0 of {owner} must lie inside bounds; got x0[{j}] = "
                                  f"{float(x0[j])!r} outside "
                                  f"[{float(low[j])!r}, {float(high[j])!r}]")
    n = as_int(n_particles, "n_particles", owner, low=2 if even_particles else 1)
    if even_particles and n % 2:
        raise ValidationError(f"n_particles of {owner} must be even (the swarm is split into "
                              f"two halves); got {n}")
    try:
        rng = np.random.default_rng(seed)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"seed of {owner} must be None, an int or a numpy.random."
                              f"Generator; got {seed!r} ({exc})") from None
    return _Config(
        owner=owner, objective=objective, x0=x0, low=low, high=high, n_particles=n,
        max_iter=as_int(max_iter, "max_iter", owner, low=0),
        w=as_float(w, "w", owner, low=0.0),
        c1=as_float(c1, "c1", owner, low=0.0),
        c2=as_float(c2, "c2", owner, low=0.0),
        init_spread=as_float(init_spread, "init_spread", owner, low=0.0, low_open=True),
        vmax=as_float(vmax, "vmax", owner, low=0.0, low_open=True) * (high - low),
        rng=rng, callback=callback)


class _CountedObjective:
    """Call the objective on a copy of the positions, check its output, count evaluations.

    ``nan`` costs are replaced by ``inf`` so that a diverging particle is simply the worst.
    """

    def __init__(self, objective: Objective, owner: str) -> None:
        self._objective = objective
        self._owner = owner
        self.nfev = 0

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        m = positions.shape[0]
        out = self._objective(positions.copy())
        try:
            costs = np.array(out, dtype=np.float64).reshape(-1) if np.ndim(out) <= 1 else None
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"objective of {self._owner} must return real costs; could "
                                  f"not convert its output ({exc})") from None
        if costs is None or costs.size != m:
            raise ShapeError(f"objective of {self._owner} must return one cost per particle, "
                             f"shape ({m},), for positions of shape {positions.shape}; got "
                             f"shape {np.shape(out)}")
        self.nfev += m
        costs[np.isnan(costs)] = np.inf
        return costs


def evaluate_gains(objective: Objective, gains: Any) -> float:
    """Cost of one position, e.g. hand-tuned PID gains (the hand-tuning baseline).

    Parameters
    ----------
    objective : callable
        Vectorised objective ``f(positions (m, d)) -> costs (m,)``; called once with ``m = 1``.
    gains : array_like, shape (d,)
        The position to evaluate, e.g. ``[Kp, Ki, Kd]``.

    Returns
    -------
    float
        The cost; ``nan`` is reported as ``inf`` as in the optimisers.

    Examples
    --------
    >>> evaluate_gains(lambda p: (p ** 2).sum(axis=1), [1.0, 2.0, 0.0])
    5.0
    """
    if not callable(objective):
        raise ValidationError(f"objective of evaluate_gains must be callable; got "
                              f"{type(objective).__name__}")
    g = as_vector(gains, "gains", "evaluate_gains")
    return float(_CountedObjective(objective, "evaluate_gains")(g[None, :])[0])


def initial_swarm(cfg: _Config, evaluate: _CountedObjective) -> _Swarm:
    """Step 1 of the paper: positions, velocities, costs, personal and global bests.

    With ``x0`` given, particle 0 is ``x0`` itself and particles 1..N-1 are
    ``x0 + init_spread * (high - low) * randn``, clipped to the bounds; without ``x0`` all
    particles are uniform in the bounds. Velocities are ``init_spread * (high - low) * randn``
    clamped to ``vmax``. Draw order: positions, then velocities.
    """
    n, d = cfg.n_particles, cfg.low.size
    scale = cfg.init_spread * cfg.width
    if cfg.x0 is None:
        x = cfg.low + cfg.width * cfg.rng.random((n, d))
    else:
        x = np.empty((n, d))
        x[0] = cfg.x0
        x[1:] = np.clip(cfg.x0 + scale * cfg.rng.standard_normal((n - 1, d)), cfg.low, cfg.high)
    v = np.clip(scale * cfg.rng.standard_normal((n, d)), -cfg.vmax, cfg.vmax)
    f = evaluate(x)
    best = int(np.argmin(f))
    return _Swarm(x=x, v=v, f=f, pbest_x=x.copy(), pbest_f=f.copy(), gbest_x=x[best].copy(),
                  gbest_f=float(f[best]))


def velocity_position_update(s: _Swarm, cfg: _Config) -> None:
    """Step 3: ``v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)``, ``x <- x + v`` in place.

    ``r1``, ``r2`` are drawn U(0, 1) per particle and per dimension (``r1`` first). The new
    velocity is clamped to ``|v_j| <= vmax_j``; a position component that leaves the bounds is
    set on the bound and its velocity component reversed and halved (damped reflecting wall;
    with absorbing walls, zeroed velocity, whole swarms were seen to freeze on a bound).
    """
    r1 = cfg.rng.random(s.x.shape)
    r2 = cfg.rng.random(s.x.shape)
    v = cfg.w * s.v + cfg.c1 * r1 * (s.pbest_x - s.x) + cfg.c2 * r2 * (s.gbest_x - s.x)
    v = np.clip(v, -cfg.vmax, cfg.vmax)
    x = s.x + v
    outside = (x < cfg.low) | (x > cfg.high)
    s.x = np.clip(x, cfg.low, cfg.high)
    v[outside] *= -WALL_DAMPING
    s.v = v


def update_bests(s: _Swarm) -> None:
    """Step 4: a particle's best moves to its position when its cost is strictly lower;
    the global best is the best of the personal bests when strictly lower than the current."""
    better = s.f < s.pbest_f
    s.pbest_x[better] = s.x[better]
    s.pbest_f[better] = s.f[better]
    best = int(np.argmin(s.pbest_f))
    if s.pbest_f[best] < s.gbest_f:
        s.gbest_x = s.pbest_x[best].copy()
        s.gbest_f = float(s.pbest_f[best])


def finite_mean(costs: np.ndarray) -> float:
    """Mean of the finite entries of ``costs``; ``nan`` when there are none."""
    ok = costs[np.isfinite(costs)]
    return float(ok.mean()) if ok.size else float("nan")


def _assemble(s: _Swarm, nit: int, nfev: int, best: list[float], mean: list[float],
              method: str, message: str, stopped: bool) -> TuningResult:
    finite = bool(np.isfinite(s.gbest_f))
    if not finite:
        message += "; no particle had a finite cost"
    return TuningResult(x=s.gbest_x.copy(), fun=s.gbest_f, nit=nit, nfev=nfev,
                        best_history=np.array(best), mean_history=np.array(mean),
                        positions=s.x.copy(), costs=s.f.copy(), method=method,
                        success=finite and not stopped, message=message)


def run(cfg: _Config, method: str,
        pre_update: Callable[[_Swarm, _Config, _CountedObjective], None] | None) -> TuningResult:
    """The main loop shared by both optimisers.

    Iteration ``G = 1..max_iter``: ``pre_update`` (the crossover step, or nothing), the
    velocity/position update, the evaluation of the new positions, the best updates, the
    history, then the callback, called after every iteration with the intermediate
    :class:`TuningResult` (a truthy return value before the last iteration stops the search).
    """
    evaluate = _CountedObjective(cfg.objective, cfg.owner)
    s = initial_swarm(cfg, evaluate)
    best, mean = [s.gbest_f], [finite_mean(s.f)]
    for it in range(1, cfg.max_iter + 1):
        if pre_update is not None:
            pre_update(s, cfg, evaluate)
        velocity_position_update(s, cfg)
        s.f = evaluate(s.x)
        update_bests(s)
        best.append(s.gbest_f)
        mean.append(finite_mean(s.f))
        if cfg.callback is not None:
            partial = _assemble(s, it, evaluate.nfev, best, mean, method,
                                f"iteration {it} of {cfg.max_iter}", False)
            if cfg.callback(partial) and it < cfg.max_iter:
                return _assemble(s, it, evaluate.nfev, best, mean, method,
                                 f"stopped by the callback after iteration {it}", True)
    return _assemble(s, cfg.max_iter, evaluate.nfev, best, mean, method,
                     "maximum number of iterations reached", False)
