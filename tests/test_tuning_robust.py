"""The robust tuning mode: warped search space, global search, polish, arguments."""

from __future__ import annotations

import numpy as np
import pytest

from hystcomp.errors import ValidationError
from hystcomp.tuning import pso, robust
from hystcomp.tuning.robust import _warp


def test_warp_by_hand():
    low, high = np.array([0.0, -1.0, 1.0, 1.0]), np.array([2000.0, 1.0, 10.0, 1000.0])
    to_x, to_s = _warp(low, high, 4.0)
    np.testing.assert_array_equal(to_x(np.zeros(4)), low)
    np.testing.assert_allclose(to_x(np.ones(4)), high, rtol=1e-15)
    # dims 0 (low = 0) and 3 (ratio 1000) are warped: x = low + (high-low)(10^(4s)-1)/9999
    mid = to_x(np.full(4, 0.5))
    np.testing.assert_allclose(mid, [2000.0 * 99.0 / 9999.0, 0.0, 5.5,
                                     1.0 + 999.0 * 99.0 / 9999.0], rtol=1e-14)
    s = np.array([0.1, 0.3, 0.7, 0.9])
    np.testing.assert_allclose(to_s(to_x(s)), s, rtol=1e-12)


def _two_basins(x):
    # a broad local basin at (0.6, 0.6) (cost 0.05) and a global one at (1e-3, 0.2) (cost 0),
    # below 0.05 only for 7e-4 < x0 < 1.4e-3: invisible on a linear scale
    x = np.atleast_2d(x)
    broad = 0.05 + ((x[:, 0] - 0.6) ** 2 + (x[:, 1] - 0.6) ** 2)
    narrow = 2.0 * ((np.log10(x[:, 0] + 1e-12) + 3.0) ** 2 + (x[:, 1] - 0.2) ** 2)
    return np.minimum(broad, narrow)


def test_robust_finds_the_narrow_basin_that_pso_from_x0_misses():
    bounds = [(0.0, 1.0), (0.0, 1.0)]
    res = robust(_two_basins, [0.6, 0.6], bounds, n_particles=8, max_iter=30, seed=0)
    assert res.fun < 1e-3
    assert abs(np.log10(res.x[0]) + 3.0) < 0.05 and abs(res.x[1] - 0.2) < 0.01
    local = pso(_two_basins, [0.6, 0.6], bounds, init_spread=0.05, max_iter=30, seed=0)
    assert local.fun > 0.04
    assert res.method == "robust" and res.success


def test_polish_improves_and_budget_counts():
    f = lambda x: np.sum((np.atleast_2d(x) - [0.3, -0.2]) ** 2, axis=1)  # noqa: E731
    bounds = [(-1.0, 1.0), (-1.0, 1.0)]
    raw = robust(f, None, bounds, n_particles=4, max_iter=3, restarts=1, polish_evals=0,
                 seed=1)
    pol = robust(f, None, bounds, n_particles=4, max_iter=3, restarts=1, polish_evals=200,
                 seed=1)
    assert pol.fun < raw.fun and pol.fun < 1e-8
    assert raw.nfev == 4 * 4 and pol.nfev <= 4 * 4 + 200 + 0
    assert np.all(np.diff(pol.best_history) <= 0) and pol.best_history[-1] == pol.fun


def test_x0_is_kept_when_better_and_bounds_hold():
    f = lambda x: np.sum(np.atleast_2d(x) ** 2, axis=1)  # noqa: E731
    bounds = [(-1.0, 2.0), (-3.0, 1.0)]
    res = robust(f, [0.0, 0.0], bounds, n_particles=4, max_iter=2, restarts=2,
                 polish_evals=0, seed=3)
    assert res.fun == 0.0 and np.array_equal(res.x, [0.0, 0.0])
    assert np.all(res.positions >= [-1.0, -3.0]) and np.all(res.positions <= [2.0, 1.0])


def test_same_seed_same_result_and_callback_per_restart():
    seen = []
    a = robust(_two_basins, None, [(0, 1), (0, 1)], n_particles=4, max_iter=5, restarts=3,
               seed=7, callback=seen.append)
    b = robust(_two_basins, None, [(0, 1), (0, 1)], n_particles=4, max_iter=5, restarts=3,
               seed=7)
    assert a.fun == b.fun and np.array_equal(a.x, b.x)
    assert len(seen) == 3 and all(r.method == "robust" for r in seen)


@pytest.mark.parametrize("kwargs, match", [({"restarts": 0}, "restarts"),
                                           ({"decades": 0.0}, "decades"),
                                           ({"polish_evals": -1}, "polish_evals")])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        robust(_two_basins, None, [(0, 1), (0, 1)], **kwargs)


def test_reduced_msma_problem_beats_hand_tuning():
    from hystcomp.reproduce.tuning_problem import msma_tuning_problem
    from hystcomp.tuning import evaluate_gains

    prob = msma_tuning_problem(duration=0.1, n_operators=100)
    hand = evaluate_gains(prob.objective, prob.hand_gains)
    res = robust(prob.objective, prob.hand_gains, prob.bounds, n_particles=4, max_iter=5,
                 restarts=2, polish_evals=20, seed=0)
    assert res.fun <= hand
    low, high = np.array(prob.bounds).T
    assert np.all(res.x >= low) and np.all(res.x <= high)


def test_restarts_alternate_log_warped_and_linear_maps():
    # Ki-like bounds [0, 1000]: a uniform swarm in the log-warped cube has its median near
    # 1000 (10^2 - 1) / 9999 = 9.9, in the linear cube near 500
    seen = []

    def f(x):
        seen.append(np.array(x[:, 0]))
        return np.zeros(x.shape[0])

    robust(f, None, [(0.0, 1000.0)], n_particles=400, max_iter=0, restarts=3,
           polish_evals=0, seed=0)
    medians = [float(np.median(batch)) for batch in seen]
    assert len(medians) == 3
    assert 5.0 < medians[0] < 20.0 and 5.0 < medians[2] < 20.0
    assert 450.0 < medians[1] < 550.0
