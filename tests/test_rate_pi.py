"""The rate-dependent PI model (``rate-pi``, theory §16): kernel against hand calculations,
beta = 0 is the classical PI bitwise, streaming == batch bitwise, the one-step map's slopes
and where its monotonicity ends, the exact compensator, refusals at the limits, the fit (its
own class on another grid from a record at three rates, held out at rates it did not see,
beside the plain PI and the noise floor; a Bouc-Wen loop behind a first-order lag),
``identify --model rate-pi`` and ``export``'s refusal."""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest

from hystcomp.cli.main import main
from hystcomp.errors import FitRejectedError, InversionError, ValidationError
from hystcomp.identification import fit_pi, fit_rate_pi
from hystcomp.identification.rate_pi import rate_weight_bound, search_time_constant
from hystcomp.model_io import load_model, read_provenance, save_model
from hystcomp.model_registry import family
from hystcomp.models import PIModel, RatePIInverse, RatePIModel
from hystcomp.testing import check_model

from ._cli import error_line
from ._user_records import bouc_wen_lag

TS = 1e-3


def _model(**over) -> RatePIModel:
    """kappa = 0.5 with a negative weight: monotone (every step slope > 0)."""
    kw = dict(p0=0.6, thresholds=[0.0, 0.1, 0.3, 0.6], weights=[0.5, 0.3, -0.2, 0.1],
              rate_weight=5e-4, sample_time=TS, offset=0.1)
    return RatePIModel(**{**kw, **over})


def _fast() -> RatePIModel:
    """kappa = 20 with weights >= 0: invertible but not monotone."""
    return _model(weights=[0.5, 0.3, 0.2, 0.1], rate_weight=2e-2)


def _walk(n: int, seed: int, step: float = 0.05) -> np.ndarray:
    return np.cumsum(np.random.default_rng(seed).normal(0.0, step, n))


def _sines(freqs, cycles: int = 3, amp: float = 1.0) -> np.ndarray:
    """``cycles`` periods of a sine at each frequency (Hz) in turn, at :data:`TS`."""
    return np.concatenate([amp * np.sin(2 * np.pi * f * np.arange(round(cycles / f / TS)) * TS)
                           for f in freqs])


def _rel_rmse(a, b) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.ptp(b))


# -- the model against its definition -------------------------------------------------------------
def test_two_samples_by_hand():
    # p0 = 1, one play r = 0.5 (weight 1), beta = 0.25 s at T_s = 1 s: kappa = 0.25.
    # u = 1 from rest: r(1) = 0.5 + 0.25 = 0.75, F = max(1 - 0.75, min(1.75, 0)) = 0.25, y = 1.25
    # u = 0.2: r(2) = 0.5 + 0.25*0.8 = 0.7, F = max(-0.5, min(0.9, 0.25)) = 0.25, y = 0.45
    # u = -1: r(3) = 0.5 + 0.25*1.2 = 0.8, F = max(-1.8, min(-0.2, 0.25)) = -0.2, y = -1.2
    m = RatePIModel(1.0, [0.5], [1.0], rate_weight=0.25, sample_time=1.0, offset=0.0)
    np.testing.assert_allclose(m([1.0, 0.2, -1.0]), [1.25, 0.45, -1.2], rtol=0, atol=1e-15)
    y, state = m.run([1.0, 0.2, -1.0])
    # [z, u(k-1), the widening beta |du| / T_s = 0.25 * 1.2]
    np.testing.assert_allclose(state, [-0.2, -1.0, 0.3], rtol=0, atol=1e-15)


def test_a_hold_after_a_fast_move_narrows_the_thresholds_at_once():
    # the same model on a ramp u = 1, 2, 3 (rate 1/s), then a hold at 3: the play is dragged at
    # u - 0.75 (F = 0.25, 1.25, 2.25); at the hold its threshold is 0.5 again, so F jumps to
    # 2.5 and y by kappa * du * p = 0.25: the model keeps no memory of the rate
    m = RatePIModel(1.0, [0.5], [1.0], rate_weight=0.25, sample_time=1.0)
    np.testing.assert_allclose(m([1.0, 2.0, 3.0, 3.0, 3.0]), [1.25, 3.25, 5.25, 5.5, 5.5],
                               rtol=0, atol=1e-15)


def test_thresholds_widen_with_the_rate_so_faster_loops_are_wider():
    # the loop's width at u = 0 (falling minus rising crossing, second period): the classical
    # PI's at 1 Hz, where the rate barely widens the thresholds (by 1e-3 * 2 pi = 0.006), and
    # wider at 20 Hz (by 0.126)
    m = _model(weights=[0.5, 0.3, 0.2, 0.1], rate_weight=1e-3)

    def width(model, f):
        n = round(1 / f / TS)
        y = model(_sines([f], cycles=2))
        return y[n + n // 2] - y[n]

    # by hand: 2 sum_i p_i min(r_i, 1 - r_i) = 2 (0.3*0.1 + 0.2*0.3 + 0.1*0.4) = 0.26 (the
    # play of 0.6 turns back 0.2 below zero)
    static = width(m.static, 1.0)
    assert static == pytest.approx(0.26, abs=1e-12)
    assert width(m, 1.0) == pytest.approx(static, rel=0.05)
    assert width(m, 20.0) > 1.2 * width(m, 1.0) > 0
    assert width(m.static, 20.0) == pytest.approx(static, rel=0.01)  # peaks between samples


def test_beta_zero_is_the_classical_pi_bitwise():
    u = _walk(3000, 0)
    m = _model(rate_weight=0.0)
    pi = PIModel(0.6, [0.0, 0.1, 0.3, 0.6], [0.5, 0.3, -0.2, 0.1], 0.1)
    assert m.static == pi
    assert np.array_equal(m(u), pi(u))
    y = pi(u)
    np.testing.assert_allclose(m.inverse()(y), pi.inverse()(y, pi.inverse_state()), rtol=0,
                               atol=1e-13)


@pytest.mark.parametrize("over, match", [
    (dict(rate_weight=-1e-9), r"rate_weight of RatePIModel must be >= 0"),
    (dict(rate_weight=float("nan")), r"rate_weight of RatePIModel"),
    (dict(sample_time=0.0), r"sample_time of RatePIModel must be > 0"),
    (dict(sample_time=-1e-3), r"sample_time of RatePIModel must be > 0"),
    (dict(thresholds=[0.1, 0.05, 0.3, 0.6]), r"thresholds"),
    (dict(weights=[0.5, 0.3]), r"weights"),
])
def test_constructor_refusals_name_parameter_and_value(over, match):
    with pytest.raises(ValidationError, match=match):
        _model(**over)


def test_limits_accepted_from_the_inside():
    assert _model(rate_weight=0.0).kappa == 0.0
    assert _model(sample_time=1e-300).kappa == pytest.approx(5e296)


@pytest.mark.parametrize("model", [_model, _fast], ids=["monotone", "fast"])
@pytest.mark.parametrize("inverse", [False, True])
def test_stream_chunks_and_batch_are_bitwise_equal(model, inverse):
    m = model()
    x = _walk(700, 3)
    if inverse:
        x = m(x)
        m = m.inverse()
    batch = m(x)
    y1, s = m.run(x[:333])
    y2, _ = m.run(x[333:], s)
    stream = m.stream()
    assert np.array_equal(np.r_[y1, y2], batch)
    assert np.array_equal([stream.step(v) for v in x], batch)


@pytest.mark.parametrize("model", [_model, _fast], ids=["monotone", "fast"])
def test_both_forms_pass_check_model(model):
    m = model()
    check_model(m)
    check_model(m.inverse(), m(np.sin(np.arange(400) / 9.0)))


# -- the one-step map ----------------------------------------------------------------------------
def _one_step(m: RatePIModel, state: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The model's output at each candidate u(k) from ``state`` (not committed)."""
    return np.array([m.run([v], state)[0][0] for v in grid])


@pytest.mark.parametrize("kappa", [0.0, 0.3, 1.0, 2.5])
def test_one_step_slopes_are_the_stated_set(kappa):
    # finite-difference slopes of the one-step map, from states reached by a random walk, are
    # (away from the kinks) members of step_slopes: kappa p0 + (1 - kappa) P_j or
    # (1 + kappa) P_j - kappa p0
    m = _model(weights=[0.5, 0.3, 0.2, 0.1], rate_weight=kappa * TS)
    allowed = m.step_slopes.ravel()
    seen = set()
    for seed in range(6):
        u = _walk(200 + 37 * seed, seed, step=0.2)
        _, state = m.run(u)
        grid = state[-2] + np.linspace(-2.0, 2.0, 4001)
        f = _one_step(m, state, grid)
        slopes = np.diff(f) / np.diff(grid)
        smooth = np.abs(np.diff(slopes, prepend=slopes[0])) < 1e-9
        for s in slopes[smooth]:
            j = int(np.argmin(np.abs(allowed - s)))
            assert abs(allowed[j] - s) < 1e-6, (s, allowed)
            seen.add(j)
    assert len(seen) >= 3


def test_monotone_for_kappa_up_to_one_and_the_limit_beyond():
    # p_i >= 0: every slope > 0 up to kappa = 1; beyond, kappa p0 + (1 - kappa) P_n < 0 once
    # P_n = 1.7 > kappa p0 / (kappa - 1) (p0 = 0.6: kappa > 1.55), and the map really falls
    for kappa, monotone in ((0.99, True), (1.0, True), (1.5, True), (1.6, False), (20.0, False)):
        m = _model(weights=[0.5, 0.3, 0.2, 0.1], rate_weight=kappa * TS)
        assert m.is_monotone is monotone and m.is_invertible()
        # after a slow rise to 1 every play is dragged: a further rise by less than
        # 1e-3 kappa / (kappa - 1) keeps them dragged, with slope kappa p0 + (1 - kappa) P_n
        _, state = m.run(np.linspace(0.0, 1.0, 1001))
        grid = 1.0 + np.linspace(0.0, 0.1, 2001)
        f = _one_step(m, state, grid)
        assert bool(np.min(np.diff(f)) >= 0) is monotone
        assert m(grid[-1:], state)[0] > f[0]       # the far side still rises (slope p0)
    # a negative weight: monotone at kappa = 0.5, not invertible at kappa = 20
    assert _model().is_monotone
    with pytest.raises(InversionError, match=r"every slope .* of its one-step map must be > 0 "
                       r"\(or kappa >= 1 with every weight >= 0; kappa = rate_weight \(1 - a\) "
                       r"/ sample_time = 20.0\); got .* at j = "):
        _model(rate_weight=2e-2).inverse()


def test_fast_model_reaches_each_output_once_on_its_side_of_the_last_input():
    # kappa = 20, weights >= 0, from states after fast random walks: on the rising side the
    # one-step map may dip below f(u(k-1)) but never falls back once above it (so every
    # output above is reached exactly once), and mirrored on the falling side; the
    # compensator's command for an output 0.5 above (below) lies on the rising (falling) side.
    # Holding u(k-1) narrows the widened thresholds at once, so the dip can exceed 2 units.
    m = _fast()
    dipped = 0
    for seed in range(8):
        _, state = m.run(_walk(150, 20 + seed, step=0.3))
        u_prev = state[-2]
        f0 = m(np.array([u_prev]), state)[0]
        for side in (1.0, -1.0):
            grid = u_prev + side * np.linspace(0.0, 10.0, 20001)
            f = side * (_one_step(m, state, grid) - f0)     # rising in the search direction
            above = f > 1e-12
            assert np.all(np.diff(f)[above[:-1]] >= -1e-12) and f[-1] > 0.5
            dipped += bool(np.min(f) < -1e-9)
            target = f0 + side * 0.5
            u = m.inverse().run(np.array([target]), m.inverse_state(state))[0][0]
            assert side * (u - u_prev) > 0
            assert m(np.array([u]), state)[0] == pytest.approx(target, abs=1e-13)
    assert dipped >= 2            # the dip is really there in some of these states


def test_invertibility_limit_of_a_negative_weight_from_both_sides():
    # kappa = 0.5, p0 = 1, one weight p: the slopes are 0.5 + 0.5 P_1 and 1.5 P_1 - 0.5 with
    # P_1 = 1 + p, so the limit is P_1 = 1/3 (p = -2/3)
    def make(p):
        return RatePIModel(1.0, [0.0, 0.5], [0.0, p], rate_weight=0.5, sample_time=1.0)

    assert make(-2.0 / 3.0 + 1e-9).is_invertible()
    with pytest.raises(InversionError, match=r"\(1 \+ kappa\) P_j - kappa p0 .* at j = 2"):
        make(-2.0 / 3.0 - 1e-9).inverse()
    with pytest.raises(InversionError, match=r"p0 must be > 0; got p0 = 0.0"):
        RatePIModel(0.0, [0.5], [1.0], rate_weight=0.0, sample_time=1.0).inverse()


@pytest.mark.parametrize("model", [_model, _fast], ids=["monotone", "fast"])
def test_model_of_the_inverse_is_the_identity_to_round_off(model):
    m = model()
    y = m(_walk(5000, 7))
    inv = m.inverse()
    u = inv(y)
    assert np.max(np.abs(m(u) - y)) <= 1e-13 * np.ptp(y)
    # from a state after a history, with the matching inverse state
    _, s = m.run(_walk(300, 8))
    yy = m(_walk(800, 9), s)
    assert np.max(np.abs(m(inv(yy, m.inverse_state(s)), s) - yy)) <= 1e-13 * np.ptp(yy)
    assert inv.inverse() == m


def test_inverse_of_the_model_is_the_identity_where_the_map_is_monotone():
    m = _model()
    u = _walk(5000, 10)
    assert np.max(np.abs(m.inverse()(m(u)) - u)) <= 1e-12
    # not monotone: a fast fall can raise the output, so another input gives the same output
    f = _fast()
    assert np.max(np.abs(f.inverse()(f(u)) - u)) > 1e-3


def test_model_file_round_trip_and_registry(tmp_path):
    fam = family("rate-pi")
    assert fam.load("model") is RatePIModel and fam.load("inverse_model") is RatePIInverse
    assert fam.c_emitter is None and "timed" in fam.tags and "candidate" not in fam.tags
    m = _model(input_unit="V", output_unit="um")
    save_model(m, tmp_path / "m.json")
    assert load_model(tmp_path / "m.json") == m
    doc = json.loads((tmp_path / "m.json").read_text())
    assert doc["rate_weight"] == 5e-4 and doc["sample_time"] == TS
    save_model(m.inverse(), tmp_path / "i.json")
    assert load_model(tmp_path / "i.json") == m.inverse()


# -- the fit --------------------------------------------------------------------------------------
def _plant() -> RatePIModel:
    """A rate PI of its own grid (40 random thresholds, kappa = 1.5, weights >= 0)."""
    r = np.sort(np.r_[0.0, np.random.default_rng(1).uniform(0.01, 0.9, 39)])
    return RatePIModel(0.4, r, 0.05 * np.exp(-2.0 * r), rate_weight=1.5e-3, sample_time=TS,
                       offset=0.2)


SIGMA = 2e-3


@pytest.fixture(scope="module")
def three_rates():
    plant = _plant()
    u = _sines([1.0, 5.0, 20.0])
    y = plant(u) + SIGMA * np.random.default_rng(2).standard_normal(u.size)
    return plant, u, y, fit_rate_pi(u, y, sample_time=TS), fit_pi(u, y, warmup=0)


def test_fit_recovers_its_own_class_on_its_own_grid_exactly():
    plant = _model(weights=[0.5, 0.3, 0.2, 0.1], rate_weight=7e-4)
    u = _sines([2.0, 10.0, 30.0])
    res = fit_rate_pi(u, plant(u), sample_time=TS, thresholds=plant.static.thresholds,
                      regularization=0.0, tolerance=1e-6)
    m = res.model
    assert m.rate_weight == pytest.approx(7e-4, rel=1e-3)
    np.testing.assert_allclose(m.static.weights, plant.static.weights, atol=1e-3)
    assert m.static.p0 == pytest.approx(0.6, abs=1e-3)
    assert res.settings["rmse"] < 1e-4 < res.settings["static_rmse"]


def test_fit_recovers_a_plant_of_another_grid_from_three_rates(three_rates):
    plant, u, y, res, _ = three_rates
    m = res.model
    assert m.n_operators == 20 and not np.array_equal(m.static.thresholds[:5],
                                                      plant.static.thresholds[:5])
    assert m.rate_weight == pytest.approx(plant.rate_weight, rel=0.1)   # measured 1.59e-3
    assert m.is_invertible()
    assert res.settings["rmse"] < 1.5 * SIGMA       # the noise, not the model
    assert res.settings["evaluations"] <= 30


@pytest.mark.parametrize("freq, limit", [(0.5, 0.1), (10.0, 0.1), (40.0, 0.5)])
def test_held_out_at_rates_the_fit_did_not_see_beside_plain_pi(three_rates, freq, limit):
    # noise-free truth at 0.5 (slower), 10 (between) and 40 Hz (faster than the fit's 20);
    # measured (percent of the output range): rate-pi 0.029 / 0.057 / 0.35, pi 0.42 / 1.59 /
    # 7.64, noise floor of the fit record 0.10
    plant, *_, res, pi = three_rates
    u = _sines([freq])
    truth = plant(u)
    e_rate = 100 * _rel_rmse(res.model(u), truth)
    e_pi = 100 * _rel_rmse(pi.model(u), truth)
    floor = 100 * SIGMA / np.ptp(truth)
    assert e_rate < limit and e_rate < 0.2 * e_pi
    assert floor == pytest.approx(0.1, rel=0.05)


def test_compensator_tracks_the_plant_at_an_unseen_rate(three_rates):
    plant, *_, res, pi = three_rates
    ref = 0.2 + 0.8 * _sines([10.0], cycles=4)
    out = plant(res.model.inverse()(ref))
    out_pi = plant(pi.model.inverse()(ref))
    e, e_pi = 100 * _rel_rmse(out, ref), 100 * _rel_rmse(out_pi, ref)
    assert e < 0.3 and e < 0.2 * e_pi          # measured 0.152 % against 1.776 %


def test_fit_on_a_bouc_wen_loop_behind_a_short_lag_falls_back_to_the_classical_pi():
    # tau = 2 ms: no beta > 0 explains the window better, so the search keeps the lower end,
    # the classical PI, the same fit as fit_pi's (measured held out at 10 Hz: 2.76 % both)
    u = _sines([1.0, 5.0, 20.0])
    y = bouc_wen_lag(u, 2e-3, TS)
    res = fit_rate_pi(u, y, sample_time=TS)
    pi = fit_pi(u, y, warmup=0).model
    assert res.model.rate_weight == 0.0 and res.settings["rmse"] == res.settings["static_rmse"]
    v = _sines([10.0])
    np.testing.assert_allclose(res.model(v), pi(v), rtol=0, atol=1e-9)


def test_fit_on_a_bouc_wen_loop_behind_a_longer_lag_is_sane():
    # tau = 5 ms: the lag is no threshold widening, but a beta > 0 (kappa near 1) explains its
    # wider fast loops in part. With the default slope floor (1e-3) the one-step map is nearly
    # flat somewhere, and check_fit refuses the fit because the compensator's command on the
    # measured output leaves the input range; with min_slope = 0.1 it is compensable and beats
    # the plain PI at every held-out rate (measured: window RMSE 0.0648 against 0.0724; held
    # out at 10 Hz 5.9 % against 7.6 %, at 40 Hz 26.5 % against 34.0 %)
    u = _sines([1.0, 5.0, 20.0])
    y = bouc_wen_lag(u, 5e-3, TS)
    with pytest.raises(FitRejectedError, match=r"rate-pi fit refused: its inverse's command on "
                       r"the measured output reaches"):
        fit_rate_pi(u, y, sample_time=TS)
    res = fit_rate_pi(u, y, sample_time=TS, min_slope=0.1)
    pi = fit_pi(u, y, warmup=0).model
    assert res.model.is_monotone and 0.5 < res.model.kappa < 1.5
    assert res.model.min_step_slope >= 0.1 * np.ptp(y) / np.ptp(u) * (1 - 1e-9)
    assert res.settings["rmse"] < 0.95 * res.settings["static_rmse"]
    for freq in (10.0, 40.0):
        v = _sines([freq])
        truth = bouc_wen_lag(v, 5e-3, TS)
        assert _rel_rmse(res.model(v), truth) <= 0.85 * _rel_rmse(pi(v), truth)


@pytest.mark.parametrize("key, value, match", [
    ("sample_time", 0.0, r"sample_time of fit_rate_pi must be > 0"),
    ("rate_weight", -1e-6, r"rate_weight of fit_rate_pi must be >= 0"),
    ("rate_range", (-1e-3, 1e-3), r"rate_range of fit_rate_pi must start at >= 0"),
    ("rate_range", (1e-3, 1e-3), r"rate_range"),
    ("tolerance", 0.0, r"tolerance of fit_rate_pi must be > 0"),
    ("tolerance", 1.0, r"tolerance of fit_rate_pi must be < 1"),
    ("warmup", None, r"warmup of fit_rate_pi must be an int >= 0"),
    ("min_slope", 0.0, r"min_slope of fit_rate_pi must be > 0"),
])
def test_fit_refusals_name_parameter_and_value(key, value, match):
    u = _sines([5.0])
    with pytest.raises(ValidationError, match=match):
        fit_rate_pi(u, _model()(u), **{key: value})


def test_fit_options_at_non_default_values():
    plant = _model(weights=[0.5, 0.3, 0.2, 0.1], rate_weight=7e-4)
    u = _sines([2.0, 10.0, 30.0])
    y = plant(u)
    fixed = fit_rate_pi(u, y, sample_time=TS, rate_weight=7e-4, n_operators=6)
    assert fixed.model.rate_weight == 7e-4 and fixed.settings["evaluations"] == 1
    assert fixed.settings["rate_range"] is None and fixed.settings["static_rmse"] is None
    # a search interval that excludes the truth ends at its nearer end
    low = fit_rate_pi(u, y, sample_time=TS, rate_range=(0.0, 3e-4), n_operators=6)
    assert low.model.rate_weight == pytest.approx(3e-4, rel=1e-2)
    assert low.settings["rmse"] > fixed.settings["rmse"]
    warm = fit_rate_pi(u, y, sample_time=TS, warmup=500, n_operators=6)
    assert warm.settings["start"] == 0 and warm.settings["warmup"] == 500
    assert rate_weight_bound(u, TS) == pytest.approx(np.ptp(u) * TS / np.max(np.abs(np.diff(u))))


def test_fit_of_20000_samples_at_six_rates_takes_under_5_s(three_rates):
    # the budget; measured 1.0 s warm (9 fits of the search)
    plant = three_rates[0]
    freqs = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
    u = np.concatenate([np.sin(2 * np.pi * f * np.arange(3334) * TS) for f in freqs])[:20_000]
    y = plant(u) + SIGMA * np.random.default_rng(0).standard_normal(u.size)
    res = fit_rate_pi(u, y, sample_time=TS)
    assert res.settings["fit_seconds"] < 5.0
    assert res.model.rate_weight == pytest.approx(plant.rate_weight, rel=0.1)


def test_feedforward_of_the_plants_own_model_tracks_exactly_at_its_sample_time():
    from hystcomp import simulate
    from hystcomp.control import InverseFeedforward
    from hystcomp.plants import PIPlant

    plant = _plant()
    ff = InverseFeedforward.from_model(plant)
    assert ff.sample_time == TS
    ref = 0.3 + 0.5 * np.sin(2 * np.pi * 20.0 * np.arange(2000) * TS)
    res = simulate(PIPlant(plant), ff, ref, sample_time=TS)
    assert res.metrics["max_abs_error"] <= 1e-12
    with pytest.raises(ValidationError, match=r"sample_time mismatch in simulate"):
        simulate(PIPlant(plant), ff, ref, sample_time=1e-4)


# -- the command line -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rates_csv(tmp_path_factory):
    plant = _plant()
    u = _sines([1.0, 5.0, 20.0, 10.0])
    y = plant(u) + SIGMA * np.random.default_rng(8).standard_normal(u.size)
    t = np.arange(u.size) * TS
    path = tmp_path_factory.mktemp("rate") / "rates.csv"
    path.write_text("t [s],u [V],y [um]\n" + "".join(
        f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), u.tolist(), y.tolist())))
    return path


def test_identify_fits_at_the_records_sample_time_like_the_library(rates_csv, tmp_path, capsys):
    out = tmp_path / "rate.json"
    assert main(["identify", str(rates_csv), "--model", "rate-pi", "--operators", "8",
                 "--train-fraction", "0.8", "--no-plot", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "fitting rate-pi with 8 operators" in text and "validation: RMSE" in text
    from hystcomp.datasets import load_csv

    data = load_csv(rates_csv)
    stop = int(0.8 * data.u.size)
    lib = fit_rate_pi(data.u, data.y, n_operators=8, sample_time=data.sample_time, stop=stop,
                      input_unit="V", output_unit="um").model
    model = load_model(out)
    assert model == lib and model.sample_time == pytest.approx(TS, rel=1e-12)
    assert read_provenance(out)["fit_settings"]["model"] == "rate-pi"


def test_identify_refuses_least_squares_options_and_takes_a_warmup(rates_csv, tmp_path, capsys):
    assert main(["identify", str(rates_csv), "--model", "rate-pi", "--method", "recursive",
                 "-o", str(tmp_path / "x.json")]) == 2
    assert "applies to the least-squares families" in error_line(capsys)
    out = tmp_path / "w.json"
    assert main(["identify", str(rates_csv), "--model", "rate-pi", "--operators", "6",
                 "--warmup", "0.5", "--no-plot", "-o", str(out)]) == 0
    capsys.readouterr()
    assert read_provenance(out)["fit_settings"]["warmup"] == 500     # 0.5 s at 1 ms


def test_export_refuses_rate_pi_with_one_line(tmp_path, capsys):
    save_model(_model(input_unit="V", output_unit="um"), tmp_path / "m.json")
    assert main(["export", str(tmp_path / "m.json"), "--out", str(tmp_path / "c")]) == 2
    line = error_line(capsys)
    assert "export has no C emitter for RatePIModel's compensator RatePIInverse" in line
    assert not (tmp_path / "c").exists()


def test_cli_simulate_runs_at_the_models_sample_time(rates_csv, tmp_path, capsys):
    out = tmp_path / "rate.json"
    assert main(["identify", str(rates_csv), "--model", "rate-pi", "--operators", "6",
                 "--no-plot", "-o", str(out)]) == 0
    capsys.readouterr()
    args = ["simulate", "--plant", "pi", "--controller", "open-loop", "--model", str(out),
            "--no-plot"]
    assert main([*args, "--out", str(tmp_path / "sim")]) == 0
    text = capsys.readouterr().out
    assert float(re.search(r"max_abs_error\s+(\S+)", text).group(1)) <= 1e-9
    assert ", 1000 samples, " in text       # the default 1 s reference at 1 ms
    assert main([*args, "--sample-time", "0.01", "--out", str(tmp_path / "sim2")]) == 2
    assert ("sample_time mismatch in hystcomp simulate: the sample time of the --model file is "
            "0.001 s but --sample-time is 0.01 s") in error_line(capsys)


@pytest.mark.parametrize("refused_above", [None, 1.5e-3])
def test_time_constant_search_finds_the_minimum_and_ranks_refused_fits_last(refused_above):
    # cost (ln tau - ln 1.1e-3)^2 on a grid around it: the refinement finds 1.1e-3 to the
    # tolerance; refused fits (cost inf) above 1.5e-3 inside the bracket [1e-4, 1e-2] rank last
    # without NaN arithmetic in the bounded search (warnings are errors here)
    def cost(tau):
        if refused_above is not None and tau > refused_above:
            return math.inf, None
        return (100.0 if tau == 0 else (math.log(tau) - math.log(1.1e-3)) ** 2), tau

    calls = []

    def refine(tau, coarse):
        calls.append(tau)
        return cost(tau)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        best, tau = search_time_constant([0.0, 1e-4, 1e-3, 1e-2], cost, refine)
    assert tau == pytest.approx(1.1e-3, rel=1e-3) and best < 1e-6
    assert len(calls) == len(set(calls))            # refine once per time constant
    if refused_above is not None:
        assert any(t > refused_above for t in calls)  # the refused side was visited
