"""Tests of hystcomp.tuning: crossover PSO (Zhou et al. 2016, 2.4.2) and classical PSO."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hystcomp.errors import ShapeError, ValidationError
from hystcomp.tuning import TuningResult, crossover_pso, evaluate_gains, plot_convergence, pso
from hystcomp.tuning import _swarm
from hystcomp.tuning.crossover_pso import _crossover, _crossover_step, _select, _sort_swarm

METHODS = [pso, crossover_pso]
BOX = [(-2.0, 2.0)] * 3
START = [1.5, 1.5, -1.5]
SHIFT = np.array([0.3, -1.2, 0.7])


def sphere(p):
    return (p ** 2).sum(axis=1)


def shifted_quadratic(p):
    return (((p - SHIFT) * [1.0, 2.0, 3.0]) ** 2).sum(axis=1)


def rosenbrock(p):
    return (100.0 * (p[:, 1:] - p[:, :-1] ** 2) ** 2 + (1.0 - p[:, :-1]) ** 2).sum(axis=1)


class StubRng:
    """Deterministic stand-in for numpy.random.Generator: returns the queued arrays in order."""

    def __init__(self, *draws):
        self.draws = [np.asarray(d) for d in draws]

    def integers(self, low, high, size):
        out = self.draws.pop(0)
        assert out.shape == (size,) and out.min() >= low and out.max() < high
        return out

    def random(self, shape):
        out = self.draws.pop(0)
        assert out.shape == shape
        return out


class Counting:
    """Objective wrapper counting the rows it is asked to evaluate."""

    def __init__(self, f):
        self.f, self.rows, self.calls = f, 0, []

    def __call__(self, p):
        self.rows += p.shape[0]
        self.calls.append(p.shape)
        return self.f(p)


# -- convergence on functions with a known optimum --------------------------------------------
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("f, optimum, n, iters, tol", [
    (sphere, np.zeros(3), 10, 100, 1e-4),
    (shifted_quadratic, SHIFT, 20, 200, 1e-4),
    (rosenbrock, np.ones(3), 30, 1000, 2e-2),
])
def test_converges_to_known_optimum(method, f, optimum, n, iters, tol):
    res = method(f, START, BOX, n, iters, seed=0)
    assert np.max(np.abs(res.x - optimum)) < tol
    assert res.fun == pytest.approx(float(f(res.x[None, :])[0]), abs=0)
    assert res.success and res.nit == iters


@pytest.mark.parametrize("method", METHODS)
def test_converges_without_x0(method):
    res = method(shifted_quadratic, None, BOX, 20, 200, seed=3)
    np.testing.assert_allclose(res.x, SHIFT, atol=1e-4)


@pytest.mark.parametrize("method", METHODS)
def test_optimum_on_a_bound_is_reached_and_bounds_hold(method):
    low = np.array([-1.0, 0.5, 2.0])
    high = np.array([1.0, 3.0, 2.5])
    seen = []
    res = method(lambda p: p.sum(axis=1), [0.0, 1.0, 2.2], np.c_[low, high], 8, 100, seed=1,
                 callback=lambda r: seen.append(r.positions))
    np.testing.assert_allclose(res.x, low, atol=1e-9)
    for pos in seen:
        assert np.all(pos >= low) and np.all(pos <= high)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("d", [1, 5])
def test_any_dimension(method, d):
    res = method(sphere, np.full(d, 0.5), [(-1.0, 1.0)] * d, 10, 150, seed=2)
    assert res.x.shape == (d,) and res.positions.shape == (10, d)
    assert np.max(np.abs(res.x)) < 1e-3


def test_crossover_pso_paper_setting_improves_hand_tuned_gains():
    # A PID-like scaled problem: optimum near the paper's PSO gains, start at its hand gains.
    target = np.array([0.0161, 0.00004, 0.0242])
    scale = np.array([0.05, 0.005, 0.05])
    f = lambda p: (((p - target) / scale) ** 2).sum(axis=1)
    x0 = [0.01, 0.001, 0.02]
    bounds = [(0.0, 0.05), (0.0, 0.005), (0.0, 0.05)]
    res = crossover_pso(f, x0, bounds, seed=0)
    assert res.nfev == 8 + 50 * 12
    assert res.fun < evaluate_gains(f, x0) / 100


# -- determinism, counting, history -----------------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
def test_same_seed_bitwise_same_result(method):
    a = method(rosenbrock, START, BOX, 8, 30, seed=42)
    b = method(rosenbrock, START, BOX, 8, 30, seed=np.random.default_rng(42))
    for field in ("x", "best_history", "mean_history", "positions", "costs"):
        assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True)
    assert (a.fun, a.nit, a.nfev, a.message) == (b.fun, b.nit, b.nfev, b.message)
    c = method(rosenbrock, START, BOX, 8, 30, seed=43)
    assert not np.array_equal(a.positions, c.positions)


@pytest.mark.parametrize("method, per_iter", [(pso, 1.0), (crossover_pso, 1.5)])
def test_nfev_counts_every_particle_evaluation(method, per_iter):
    f = Counting(sphere)
    res = method(f, START, BOX, 6, 7, seed=0)
    assert res.nfev == f.rows == 6 + int(7 * 6 * per_iter)
    if method is crossover_pso:  # children (N/2) then moved swarm (N), each iteration
        assert f.calls == [(6, 3)] + [(3, 3), (6, 3)] * 7


@pytest.mark.parametrize("method", METHODS)
def test_history_and_x0_as_particle_zero(method):
    f = Counting(rosenbrock)
    zero = method(f, START, BOX, 8, 0, seed=5)
    np.testing.assert_array_equal(zero.positions[0], START)
    assert zero.nit == 0 and zero.nfev == 8 and zero.best_history.shape == (1,)
    res = method(rosenbrock, START, BOX, 8, 40, seed=5)
    assert res.best_history.shape == res.mean_history.shape == (41,)
    assert np.all(np.diff(res.best_history) <= 0)
    assert res.best_history[-1] == res.fun
    assert res.best_history[0] == zero.fun == zero.costs.min()
    assert res.fun <= evaluate_gains(rosenbrock, START)
    assert res.mean_history[-1] == pytest.approx(res.costs.mean())


@pytest.mark.parametrize("method", METHODS)
def test_objective_gets_a_copy(method):
    def vandal(p):
        out = sphere(p)
        p[:] = 99.0
        return out

    a = method(vandal, START, BOX, 8, 20, seed=9)
    b = method(sphere, START, BOX, 8, 20, seed=9)
    assert np.array_equal(a.positions, b.positions) and a.fun == b.fun


# -- diverging particles ----------------------------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
def test_inf_and_nan_costs_do_not_break_the_run(method):
    def f(p):
        c = shifted_quadratic(p)
        c[p[:, 0] > 1.0] = np.inf  # "diverging" region, includes part of the start cloud
        c[p[:, 1] > 1.0] = np.nan
        return c

    res = method(f, START, BOX, 20, 200, seed=4)
    np.testing.assert_allclose(res.x, SHIFT, atol=1e-4)
    assert res.success and np.isfinite(res.fun)
    assert not np.any(np.isnan(res.costs))
    start = method(f, START, BOX, 20, 0, seed=4)
    assert np.isinf(start.costs).sum() >= 10  # most of the start cloud diverges
    assert np.all(np.isfinite(res.mean_history[np.isfinite(res.best_history)]))


@pytest.mark.parametrize("method", METHODS)
def test_all_diverging(method):
    res = method(lambda p: np.full(p.shape[0], np.nan), START, BOX, 4, 5, seed=0)
    assert res.fun == np.inf and not res.success
    assert "no particle had a finite cost" in res.message
    assert np.all(np.isnan(res.mean_history)) and np.all(np.isinf(res.costs))


def test_mean_history_ignores_infinite_costs():
    assert _swarm.finite_mean(np.array([1.0, np.inf, 3.0])) == 2.0
    assert np.isnan(_swarm.finite_mean(np.array([np.inf, np.inf])))


# -- callback ---------------------------------------------------------------------------------
@pytest.mark.parametrize("method, per_iter", [(pso, 8), (crossover_pso, 12)])
def test_callback_stops_early(method, per_iter):
    seen = []

    def cb(r):
        seen.append(r)
        return r.nit == 3

    res = method(sphere, START, BOX, 8, 50, seed=0, callback=cb)
    assert [r.nit for r in seen] == [1, 2, 3]
    assert all(isinstance(r, TuningResult) for r in seen)
    assert res.nit == 3 and res.nfev == 8 + 3 * per_iter and res.best_history.shape == (4,)
    assert not res.success and "callback" in res.message
    full = method(sphere, START, BOX, 8, 50, seed=0)
    np.testing.assert_array_equal(res.best_history, full.best_history[:4])


def test_callback_returning_none_runs_to_the_end():
    calls = []
    res = pso(sphere, START, BOX, 4, 6, seed=0, callback=lambda r: calls.append(r.nit))
    assert calls == [1, 2, 3, 4, 5, 6] and res.nit == 6 and res.success


# -- the step functions on hand-made swarms ---------------------------------------------------
def hand_swarm(n=8, d=3):
    # particle k (0-based) has genes 10 k + [1, 2, 3]: every value is distinct
    return 10.0 * np.arange(n)[:, None] + np.arange(1, d + 1)


def test_crossover_pairs_n_half_plus_i_with_n_plus_one_minus_i():
    pos = hand_swarm()
    children, genes = _crossover(pos, StubRng([0, 1, 2, 1]))
    expected = np.array([
        [71.0, 42.0, 43.0],   # particle 5 (1-based) takes gene 0 of particle 8
        [51.0, 62.0, 53.0],   # particle 6 takes gene 1 of particle 7
        [61.0, 62.0, 53.0],   # particle 7 takes gene 2 of particle 6
        [71.0, 42.0, 73.0],   # particle 8 takes gene 1 of particle 5
    ])
    np.testing.assert_array_equal(children, expected)
    np.testing.assert_array_equal(genes, [0, 1, 2, 1])
    np.testing.assert_array_equal(pos, hand_swarm())  # input untouched


def test_crossover_changes_exactly_one_gene_from_the_partner():
    pos = hand_swarm(12, 3)
    children, genes = _crossover(pos, np.random.default_rng(0))
    for k in range(6):
        parent, partner = pos[6 + k], pos[11 - k]
        diff = np.flatnonzero(children[k] != parent)
        assert diff.tolist() == [genes[k]]
        assert children[k, genes[k]] == partner[genes[k]]


def test_crossover_middle_particle_pairs_with_itself_when_half_is_odd():
    pos = hand_swarm(6, 3)
    children, _ = _crossover(pos, StubRng([2, 0, 1]))
    np.testing.assert_array_equal(children[1], pos[4])  # particle 5 = N+1-2 for N = 6
    np.testing.assert_array_equal(children[0], [31.0, 32.0, 53.0])


def test_select_takes_the_best_half_of_children_and_parents():
    pick = _select(np.array([5.0, 1.0, np.inf, 3.0]), np.array([2.0, 4.0, 6.0, 8.0]))
    np.testing.assert_array_equal(pick, [1, 4, 3, 5])  # costs 1, 2, 3, 4
    np.testing.assert_array_equal(_select(np.array([2.0]), np.array([2.0])), [0])  # child wins tie
    np.testing.assert_array_equal(_select(np.array([np.inf, np.inf]), np.array([1.0, np.inf])),
                                  [2, 0])


def test_sort_swarm_orders_by_cost_and_carries_the_particle_state():
    x = hand_swarm(4, 2)
    s = _swarm._Swarm(x=x.copy(), v=-x, f=np.array([3.0, np.inf, 1.0, 3.0]), pbest_x=x + 0.5,
                      pbest_f=np.array([3.0, 7.0, 0.5, 2.0]), gbest_x=x[2], gbest_f=0.5)
    _sort_swarm(s)
    order = [2, 0, 3, 1]  # stable: the two costs 3 keep their order, inf last
    np.testing.assert_array_equal(s.x, x[order])
    np.testing.assert_array_equal(s.v, -x[order])
    np.testing.assert_array_equal(s.pbest_x, x[order] + 0.5)
    np.testing.assert_array_equal(s.pbest_f, [0.5, 3.0, 2.0, 7.0])


def test_crossover_step_selection_and_heredity():
    n, d = 4, 2
    x = np.array([[4.0, 4.0], [1.0, 1.0], [3.0, 3.0], [2.0, 2.0]])
    f = x[:, 0].copy()  # cost = first gene; sorted order 1, 3, 2, 0
    v = np.arange(8.0).reshape(n, d)
    pbest_x = x.copy()
    pbest_f = f.copy()
    s = _swarm._Swarm(x=x.copy(), v=v.copy(), f=f.copy(), pbest_x=pbest_x, pbest_f=pbest_f,
                      gbest_x=x[1].copy(), gbest_f=1.0)
    # sorted: [1,1], [2,2], [3,3], [4,4]; children: particle 3 takes gene 0 of particle 4 ->
    # [4, 3]; particle 4 takes gene 0 of particle 3 -> [3, 4]. Costs: children 4, 3 (ties
    # with parents 3 and 4); on a tie the child comes first.
    costs = {(4.0, 3.0): 0.5, (3.0, 4.0): 3.0}  # the first child beats everything
    f_child = lambda p: np.array([costs[tuple(r)] for r in p])
    cfg = _swarm.check_args("t", f_child, None, [(0, 5)] * d, n, 1, 0.5, 1, 1, 0.1, 1.0, 0,
                            None, even_particles=True)
    cfg = _swarm._Config(**{**cfg.__dict__, "rng": StubRng([0, 0])})
    ev = _swarm._CountedObjective(f_child, "t")
    _crossover_step(s, cfg, ev)
    assert ev.nfev == 2
    # better half untouched, in sorted order
    np.testing.assert_array_equal(s.x[:2], [[1.0, 1.0], [2.0, 2.0]])
    np.testing.assert_array_equal(s.v[:2], v[[1, 3]])
    # pool: children (0.5, 3.0), parents [3,3] (3.0), [4,4] (4.0) -> child 0, child 1 (tie)
    np.testing.assert_array_equal(s.x[2:], [[4.0, 3.0], [3.0, 4.0]])
    np.testing.assert_array_equal(s.f[2:], [0.5, 3.0])
    # heredity: child 0 descends from sorted particle 2 (orig index 2), child 1 from sorted 3
    np.testing.assert_array_equal(s.v[2:], v[[2, 0]])
    # child 0 beat its inherited personal best (3.0) and the global best (1.0)
    np.testing.assert_array_equal(s.pbest_x[2], [4.0, 3.0])
    assert s.pbest_f[2] == 0.5 and s.gbest_f == 0.5
    np.testing.assert_array_equal(s.gbest_x, [4.0, 3.0])
    # child 1 (cost 3) beat the pbest it inherited from [4, 4] (cost 4)
    np.testing.assert_array_equal(s.pbest_x[3], [3.0, 4.0])
    assert s.pbest_f[3] == 3.0


def test_velocity_position_update_hand_calculation():
    cfg = _swarm.check_args("t", sphere, None, [(-1.0, 1.0), (0.0, 10.0)], 2, 1, 0.5, 1.0, 2.0,
                            0.1, 0.2, 0, None, even_particles=False)
    r1 = np.array([[0.5, 0.5], [0.1, 0.0]])
    r2 = np.array([[0.25, 0.0], [0.0, 0.0]])
    cfg = _swarm._Config(**{**cfg.__dict__, "rng": StubRng(r1, r2)})
    s = _swarm._Swarm(x=np.array([[0.0, 5.0], [0.9, 9.0]]), v=np.array([[0.2, 0.4], [0.2, 4.0]]),
                      f=np.zeros(2), pbest_x=np.array([[0.4, 6.0], [0.9, 9.0]]),
                      pbest_f=np.zeros(2), gbest_x=np.array([0.4, 6.0]), gbest_f=0.0)
    _swarm.velocity_position_update(s, cfg)
    # particle 0: v = 0.5*0.2 + 1*0.5*0.4 + 2*0.25*0.4 = 0.5 -> clamped to vmax 0.2*2 = 0.4
    #             v = 0.5*0.4 + 1*0.5*1.0 + 0 = 0.7 (vmax 2.0)
    # particle 1: v = 0.5*0.2 + 0 + 0 = 0.1 -> x = 1.0 exactly on the bound, kept
    #             v = 0.5*4.0 = 2.0 -> x = 11 > 10: put on 10, v reversed and halved -> -1.0
    np.testing.assert_allclose(s.x, [[0.4, 5.7], [1.0, 10.0]])
    np.testing.assert_allclose(s.v, [[0.4, 0.7], [0.1, -1.0]])


def test_update_bests_needs_strict_improvement():
    s = _swarm._Swarm(x=np.array([[1.0], [2.0], [3.0]]), v=np.zeros((3, 1)),
                      f=np.array([5.0, 1.0, np.inf]), pbest_x=np.array([[0.0], [0.0], [0.0]]),
                      pbest_f=np.array([5.0, 2.0, 9.0]), gbest_x=np.array([7.0]), gbest_f=1.0)
    _swarm.update_bests(s)
    np.testing.assert_array_equal(s.pbest_x.ravel(), [0.0, 2.0, 0.0])
    np.testing.assert_array_equal(s.pbest_f, [5.0, 1.0, 9.0])
    assert s.gbest_f == 1.0 and s.gbest_x[0] == 7.0  # a tie does not move the global best


# -- properties -------------------------------------------------------------------------------
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), half=st.integers(1, 5), d=st.integers(1, 4),
       width=st.floats(1e-3, 1e3), iters=st.integers(0, 8), crossover=st.booleans())
def test_invariants(seed, half, d, width, iters, crossover):
    rng = np.random.default_rng(seed)
    low = rng.uniform(-width, width, d)
    high = low + width
    centre = rng.uniform(low, high)
    f = lambda p: np.where(p[:, 0] > centre[0], np.inf, ((p - centre) ** 2).sum(axis=1))
    method = crossover_pso if crossover else pso
    seen = []
    res = method(f, None, np.c_[low, high], 2 * half, iters, seed=seed,
                 callback=lambda r: seen.append(r.positions))
    for pos in seen + [res.positions]:
        assert np.all(pos >= low) and np.all(pos <= high)
    assert np.all(np.diff(res.best_history) <= 0)
    assert res.fun == res.best_history[-1]
    if np.isfinite(res.fun):
        assert res.fun == f(res.x[None, :])[0]
    assert res.nfev == 2 * half * (1 + iters * (1.5 if crossover else 1.0))


# -- the interface: arguments, evaluate_gains, plot -------------------------------------------
@pytest.mark.parametrize("kwargs, error, match", [
    ({"bounds": [0.0, 1.0, 2.0]}, ShapeError,
     r"bounds of crossover_pso must have shape \(d, 2\)"),
    ({"bounds": [(0, 1, 2)] * 3}, ShapeError, r"got an array of shape \(3, 3\)"),
    ({"bounds": [(0, 1), (0, np.inf), (0, 1)]}, ValidationError,
     r"finite; got bounds\[1\]\[1\] = inf"),
    ({"bounds": [(0, 1), (1, 1), (0, 1)]}, ValidationError,
     r"low < high; got bounds\[1\] = \(1.0, 1.0\)"),
    ({"bounds": [("a", 1)] * 3}, ValidationError, "numeric"),
    ({"x0": [0.5, 0.5]}, ShapeError, r"x0 of crossover_pso must have one entry per bound"),
    ({"x0": [0.5, 2.0, 0.5]}, ValidationError,
     r"inside bounds; got x0\[1\] = 2.0 outside \[0.0, 1.0\]"),
    ({"x0": [0.5, np.nan, 0.5]}, ValidationError, "x0 of crossover_pso must be finite"),
    ({"n_particles": 7}, ValidationError,
     r"n_particles of crossover_pso must be even \(.*\); got 7"),
    ({"n_particles": 0}, ValidationError, "n_particles of crossover_pso must be >= 2; got 0"),
    ({"n_particles": 2.0}, ValidationError, "must be an integer"),
    ({"max_iter": -1}, ValidationError, "max_iter of crossover_pso must be >= 0; got -1"),
    ({"w": -0.1}, ValidationError, "w of crossover_pso must be >= 0"),
    ({"c2": np.inf}, ValidationError, "c2 of crossover_pso must be finite"),
    ({"vmax": 0.0}, ValidationError, "vmax of crossover_pso must be > 0"),
    ({"init_spread": -1.0}, ValidationError, "init_spread of crossover_pso must be > 0"),
    ({"seed": "abc"}, ValidationError, "seed of crossover_pso"),
    ({"callback": 3}, ValidationError, "callback of crossover_pso must be callable"),
    ({"objective": None}, ValidationError, "objective of crossover_pso must be callable"),
])
def test_bad_arguments_are_refused(kwargs, error, match):
    args = {"objective": sphere, "x0": [0.5] * 3, "bounds": [(0.0, 1.0)] * 3}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        crossover_pso(**args)


def test_pso_accepts_odd_and_single_particle_swarms():
    assert pso(sphere, START, BOX, 1, 3, seed=0).nfev == 4
    assert pso(sphere, START, BOX, 7, 3, seed=0).positions.shape == (7, 3)
    with pytest.raises(ValidationError, match="n_particles of pso must be >= 1; got 0"):
        pso(sphere, START, BOX, 0)


@pytest.mark.parametrize("bad", [lambda p: np.zeros(p.shape[0] + 1), lambda p: np.zeros(p.shape),
                                 lambda p: 1.0])
def test_objective_with_wrong_output_shape(bad):
    with pytest.raises(ShapeError, match=r"one cost per particle, shape \(8,\)"):
        pso(bad, START, BOX, 8, 2, seed=0)


def test_evaluate_gains():
    assert evaluate_gains(sphere, [1.0, 2.0, 2.0]) == 9.0
    assert evaluate_gains(lambda p: np.array([np.nan]), [1.0]) == np.inf
    with pytest.raises(ShapeError, match="gains of evaluate_gains must be 1-D"):
        evaluate_gains(sphere, [[1.0, 2.0]])


def test_plot_returns_a_figure():
    from matplotlib.figure import Figure

    a = crossover_pso(sphere, START, BOX, 8, 10, seed=0)
    b = pso(sphere, START, BOX, 8, 10, seed=0)
    fig = a.plot()
    assert isinstance(fig, Figure) and len(fig.axes[0].lines) == 2
    assert fig.axes[0].get_yscale() == "log"
    fig2 = plot_convergence([a, b], labels=["x", "y"])
    assert len(fig2.axes[0].lines) == 4
    with pytest.raises(ShapeError, match="one entry per result"):
        plot_convergence([a, b], labels=["x"])
    import matplotlib.pyplot as plt

    plt.close("all")
