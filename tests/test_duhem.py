"""The Duhem oscillator (``duhem-oscillator``, theory §17): the operator and the kernel against
hand calculations (constant slopes, the exponential of a linear slope, the static deflection),
the kernel against the package's independent Bouc-Wen simulator (the Bouc-Wen slopes are
piecewise linear: exact on knots at their kink), streaming == batch bitwise, the fit
(recovery of its own class on its own grid choice, the start chosen among the splits where
the fixed half is poor, plants of other classes: the linear oscillator and the reduced
Bouc-Wen benchmark, fit time), options at non-default values,
refusals at the limits from both sides, the feedforward, the registry, model files,
``export``'s refusal and ``identify``."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hystcomp.cli.main import main
from hystcomp.errors import ValidationError
from hystcomp.identification import fit_duhem_oscillator, fit_hysteretic_oscillator
from hystcomp.model_io import load_model, save_model
from hystcomp.model_registry import family
from hystcomp.models import DuhemOscillatorModel, HystereticOscillatorModel
from hystcomp.models.oscillator import MAX_KNOTS
from hystcomp.plants.bouc_wen_benchmark import (OVERSAMPLING, PARAMETERS, SAMPLE_RATE,
                                                benchmark_data, simulate_bouc_wen)
from hystcomp.testing import check_model

from ._cli import error_line
from .test_oscillator import TS, _force, _rms

#: The class of the tests: 1 kg, 5 N s/m, 1e4 N/m; a slope falling from 3e4 to 5e3 N/m along
#: rising branches and rising along falling ones (a softening loop), 5 knots over +-300 N.
TRUE = dict(mass=1.0, damping=5.0, stiffness=1e4, rising=[3e4, 2.5e4, 1.5e4, 8e3, 5e3],
            falling=[5e3, 8e3, 1.5e4, 2.5e4, 3e4], force_range=[-300.0, 300.0])


def _true(**kw) -> DuhemOscillatorModel:
    return DuhemOscillatorModel(**{**TRUE, **kw}, sample_time=TS)


def _constant(a_up: float, a_down: float, **kw) -> DuhemOscillatorModel:
    return DuhemOscillatorModel(1.0, 40.0, 100.0, [a_up, a_up], [a_down, a_down], [-1.0, 1.0],
                                sample_time=1e-3, **kw)


# -- the operator and the kernel --------------------------------------------------------------
def test_constant_slopes_give_a_parallelogram_by_hand():
    # dz/dy = 50 rising, 20 falling: up to 0.3 gives 15, back down to 0.1 gives 15 - 4 = 11
    m = _constant(50.0, 20.0)
    y = np.concatenate((np.linspace(0.0, 0.3, 31), np.linspace(0.29, 0.1, 20)))
    z = m.hysteretic_force(y)
    assert z[30] == pytest.approx(15.0, rel=1e-13)
    assert z[-1] == pytest.approx(11.0, rel=1e-13)
    np.testing.assert_allclose(m.restoring_force(y), 100.0 * y + z, rtol=0, atol=1e-12)


def test_a_linear_slope_gives_the_exponential_by_hand():
    # f(z) = 1 + z on knots (-0.5, 2): dz/dy = 1 + z from 0 is z = exp(y) - 1 while z <= 2
    m = DuhemOscillatorModel(1.0, 1.0, 1.0, [0.5, 3.0], [1.0, 1.0], [-0.5, 2.0],
                             sample_time=1e-3)
    y = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(m.hysteretic_force(y), np.expm1(y), rtol=1e-8)
    # outside the knots the slope is the end value: beyond z = 2 it is 3, z = 2 + 3 (y - ln 3)
    y = np.linspace(0.0, 1.5, 1501)
    z = m.hysteretic_force(y)
    beyond = y > np.log(3.0) + 0.01
    np.testing.assert_allclose(z[beyond], 2.0 + 3.0 * (y[beyond] - np.log(3.0)), rtol=1e-6)


def test_overdamped_step_settles_at_the_static_deflection_by_hand():
    # z = 50 y from rest on a rising branch: (100 + 50) y = 1.5 -> y = 0.01
    m = _constant(50.0, 7.0)
    y = m(np.full(10000, 1.5))
    assert np.all(np.diff(y) >= 0)          # overdamped: z stays on the rising branch
    assert abs(y[-1] - 0.01) < 1e-12
    assert m.restoring_force(y)[-1] == pytest.approx(1.5, rel=1e-12)


def test_kernel_with_the_bouc_wen_slopes_reproduces_the_benchmark_simulator():
    """f_s(z) = alpha - beta z (s gamma + delta sign z) is linear on either side of z = 0: on
    knots (-400, 0, 400) the Duhem oscillator is the Bouc-Wen oscillator, and 20 substeps are
    the simulator's own RK4 steps on a linearly interpolated input (the model's sample k
    ends the interval from u(k-1), u(-1) = 0 at rest: the simulator's sample k + 1)."""
    m_, c, k, alpha, beta, gamma, delta, _ = PARAMETERS
    knots = np.array([-400.0, 0.0, 400.0])
    rising = alpha - beta * knots * (gamma + delta * np.sign(knots))
    falling = alpha - beta * knots * (-gamma + delta * np.sign(knots))
    model = DuhemOscillatorModel(m_, c, k, rising, falling, [-400.0, 400.0],
                                 1.0 / SAMPLE_RATE, OVERSAMPLING)
    u = 50.0 * _force(3000, seed=3) / 100.0
    f = 2 * OVERSAMPLING
    u0 = np.concatenate(([0.0], u))
    fine = np.interp(np.arange(f * u.size + 1) / f, np.arange(u0.size), u0)
    y_bw, z_bw = (s[1:] for s in simulate_bouc_wen(fine, force=True))
    assert np.max(np.abs(z_bw)) < 400.0
    y = model(u)
    assert _rms(y - y_bw) < 1e-9 * _rms(y_bw), _rms(y - y_bw) / _rms(y_bw)
    # the operator along the sampled displacement misses what happens between the samples
    assert _rms(model.hysteretic_force(y) - z_bw) < 0.05 * _rms(z_bw)


def test_streaming_in_chunks_equals_batch_bitwise():
    m = _true()
    u = _force(3000)
    whole = m(u)
    y1, s = m.run(u[:777])
    y2, _ = m.run(u[777:], s)
    stream = m.stream()
    stepped = np.array([stream.step(float(x)) for x in u[:500]])
    assert np.array_equal(np.concatenate((y1, y2)), whole)
    assert np.array_equal(stepped, whole[:500])
    assert s[3] != 0.0                       # z is in the state
    assert "step_equals_batch" in check_model(m, u[:400])


def test_the_kernels_force_is_the_operator_along_its_displacement():
    """z of the kernel's state, sample by sample, against the operator integrated along the
    kernel's sampled displacement: they differ only where y reverses inside a sample (under
    1 % RMS at 2-60 Hz sampled at 1 kHz), whatever the substeps."""
    for substeps in (4, 32):
        m = _true(substeps=substeps)
        u = _force(4000, seed=1)
        state = m.initial_state()
        y, z = np.empty(u.size), np.empty(u.size)
        for i, x in enumerate(u):
            out, state = m.run([x], state)
            y[i], z[i] = out[0], state[3]
        assert _rms(z - m.hysteretic_force(y)) < 0.01 * _rms(z)
        assert np.max(np.abs(z)) > 250.0          # the loop crosses the outer knots


# -- the fit ----------------------------------------------------------------------------------
def _score(model, truth, seed: int = 5) -> float:
    u_new = _force(4000, seed=seed)
    return _rms(model(u_new) - truth(u_new)) / _rms(truth(u_new))


def test_fit_recovers_its_class_on_its_own_grid():
    """Noise free, 12 knots (the class has 5, the benchmark 16) over the start's own range:
    m, c and k, the slopes where the record visits them (the 5-95 % quantiles of z; 12
    uniform knots elsewhere than the class's interpolate its kinks only to a few percent) and
    the held-out output."""
    m = _true()
    u = _force(8000)
    y = m(u)
    fit = fit_duhem_oscillator(u, y, n_knots=12, sample_time=TS, iterations=60)
    got = fit.model
    assert got.n_knots == 12 and not np.array_equal(got.force_range, TRUE["force_range"])
    assert got.mass == pytest.approx(1.0, rel=2e-3)
    assert got.damping == pytest.approx(5.0, rel=0.02)
    assert got.stiffness == pytest.approx(1e4, rel=5e-3)
    grid = np.linspace(*np.quantile(m.hysteretic_force(y), [0.05, 0.95]), 50)
    for rising in (True, False):
        np.testing.assert_allclose(got.slope(grid, rising), m.slope(grid, rising), rtol=0.06)
    assert _score(got, m) < 0.005
    assert fit.settings["fit_rmse"] < 0.01 * fit.settings["start_rmse"]


def test_fit_of_a_linear_oscillator_finds_flat_slopes_that_sum_to_its_stiffness():
    """The limit without hysteresis (a plant of another class): z = f y for a constant f,
    so only k + f is determined, and it is the plant's stiffness."""
    lin = HystereticOscillatorModel(1.0, 5.0, 2e4, [], [], TS)
    u = _force(6000)
    got = fit_duhem_oscillator(u, lin(u), n_knots=8, sample_time=TS).model
    for a in (got.rising, got.falling):
        np.testing.assert_allclose(got.stiffness + a, 2e4, rtol=1e-9)
    assert got.mass == pytest.approx(1.0, rel=1e-9)
    assert got.damping == pytest.approx(5.0, rel=1e-9)
    assert _score(got, lin) < 1e-9


def test_the_start_is_chosen_among_the_splits_where_a_half_is_a_poor_one():
    """A plant of the class with a stiffer spring (k = 4e4 N/m, 0.89 of the least stiffness
    k + min f): the old fixed start (half the PI start's least stiffness, ``splits=(0.5,)``)
    is refined into a local minimum of some 1.5 % held-out error and a spring 14 % soft; the
    default candidates' free runs pick a larger split, whose refinement recovers the plant.
    The candidates' RMSEs are recorded, one per split, each the start RMSE that a fit of that
    split alone reports."""
    m = _true(stiffness=4e4)
    u = _force(8000)
    y = m(u)
    kw = dict(n_knots=12, sample_time=TS)
    new = fit_duhem_oscillator(u, y, **kw)
    half = fit_duhem_oscillator(u, y, splits=(0.5,), **kw)
    s = new.settings
    assert s["splits"] == [0.3, 0.5, 0.7, 0.9] and len(s["split_rmse"]) == 4
    # the best start is refined (and the runner-up within 2 % of it); the kept one is among them
    assert s["refined"][0] == s["splits"][int(np.argmin(s["split_rmse"]))]
    assert s["split"] in s["refined"] and s["split"] > 0.5 and 1 <= len(s["refined"]) <= 2
    assert s["start_rmse"] == s["split_rmse"][s["splits"].index(s["split"])]
    assert s["split_rmse"][1] == pytest.approx(half.settings["start_rmse"], rel=1e-12)
    assert half.settings["split"] == 0.5 and half.settings["split_rmse"] == [
        half.settings["start_rmse"]]
    assert _score(new.model, m) < 0.002
    assert _score(half.model, m) > 5 * _score(new.model, m)
    assert new.model.stiffness == pytest.approx(4e4, rel=0.01)
    assert abs(half.model.stiffness / 4e4 - 1) > 0.05


def test_fit_of_20000_samples_takes_at_most_5_s():
    m = _true()
    u = _force(20000, seed=2)
    y = m(u)
    fit_duhem_oscillator(u[:2000], y[:2000], sample_time=TS, iterations=2)  # compiled
    t0 = time.perf_counter()
    fit = fit_duhem_oscillator(u, y, sample_time=TS)
    elapsed = time.perf_counter() - t0
    assert elapsed <= 5.0, elapsed
    assert fit.settings["fit_rmse"] < 0.01 * _rms(y)


def test_benchmark_reduced_reaches_the_target_where_the_cubic_oscillator_does_not():
    """The benchmark at a reduced size (3 realisations of 2 periods of 2048 samples, a 1 Hz/s
    sweep): the Duhem oscillator is under 1e-5 m on both test sets and under a fifth of the
    cubic hysteretic oscillator's error."""
    data = benchmark_data(1, realisations=3, periods=2, period=2048, sweep_rate=1.0)
    period = data.u_ms.size

    def score(model):
        return (_rms(model(np.tile(data.u_ms, 2))[period:] - data.y_ms),
                _rms(model(data.u_sweep) - data.y_sweep))

    kw = dict(sample_time=1.0 / SAMPLE_RATE, warmup=data.warmup, check=False)
    fit = fit_duhem_oscillator(data.u_est, data.y_est, **kw)
    duhem = score(fit.model)
    cubic = score(fit_hysteretic_oscillator(data.u_est, data.y_est, degree=3, **kw).model)
    assert max(duhem) < 1e-5, duhem
    assert duhem[0] < 0.2 * cubic[0] and duhem[1] < 0.2 * cubic[1], (duhem, cubic)
    assert np.min(fit.model.rising) > 0 and np.min(fit.model.falling) > 0
    # the true m, c, k within a few percent: the Duhem class holds the Bouc-Wen force closely
    assert fit.model.mass == pytest.approx(2.0, rel=0.02)
    assert fit.model.stiffness == pytest.approx(5e4, rel=0.1)


def test_fit_options_at_non_default_values_take_effect():
    m = _true()
    u = _force(4000)
    y = m(u)
    base = fit_duhem_oscillator(u, y, n_knots=6, sample_time=TS, iterations=5)
    stiff = fit_duhem_oscillator(u, y, n_knots=6, smoothing=100.0, sample_time=TS,
                                 iterations=5)
    free = fit_duhem_oscillator(u, y, n_knots=6, smoothing=0.0, sample_time=TS, iterations=5)

    def roughness(model):
        return sum(float(np.sum(np.diff(a, 2) ** 2)) for a in (model.rising, model.falling))

    assert roughness(stiff.model) < 0.1 * roughness(base.model)
    assert roughness(free.model) >= roughness(base.model) * 0.5
    assert base.settings["evaluations"] <= 5 and base.settings["n_knots"] == 6
    assert stiff.settings["smoothing"] == 100.0
    sub = fit_duhem_oscillator(u, y, n_knots=6, substeps=2, n_operators=3, sample_time=TS,
                               iterations=5, start=500, stop=3500, warmup=200)
    assert sub.model.substeps == 2 and sub.settings["n_operators"] == 3
    assert (sub.settings["start"], sub.settings["stop"]) == (500, 3500)


@pytest.mark.parametrize("kw, match", [
    ({"n_knots": 2}, "n_knots"), ({"n_knots": MAX_KNOTS + 1}, "n_knots"),
    ({"n_operators": 0}, "n_operators"), ({"smoothing": -1e-9}, "smoothing"),
    ({"substeps": 0}, "substeps"), ({"cutoff": 1.0}, "cutoff"), ({"iterations": 0}, "iterations"),
    ({"sample_time": 0.0}, "sample_time"), ({"splits": [0.5, 0.0]}, r"splits .* \(0, 1\)"),
    ({"splits": 1.0}, r"splits .* \(0, 1\)"), ({"splits": []}, "splits .* empty")])
def test_fit_refusals_name_the_option(kw, match):
    u = _force(500)
    with pytest.raises(ValidationError, match=match):
        fit_duhem_oscillator(u, _true()(u), **{"sample_time": TS, **kw})


def test_fit_limits_are_accepted():
    u = _force(500)
    y = _true()(u)
    for n in (3, MAX_KNOTS):
        fit = fit_duhem_oscillator(u, y, n_knots=n, sample_time=TS, iterations=2)
        assert fit.model.n_knots == n and np.all(np.isfinite(fit.fitted))
    for split in (0.01, 0.99):
        fit = fit_duhem_oscillator(u, y, splits=split, sample_time=TS, iterations=2)
        assert fit.settings["split"] == split and np.all(np.isfinite(fit.fitted))


def test_fit_refuses_a_record_that_is_not_an_oscillator():
    u = _force(2000)
    with pytest.raises(ValidationError, match="positive mass, damping and stiffness"):
        fit_duhem_oscillator(u, -_true()(u), sample_time=TS)
    with pytest.raises(ValidationError, match="at least as many samples"):
        fit_duhem_oscillator(u[:20], _true()(u)[:20], n_knots=10, sample_time=TS)


# -- the model's limits -------------------------------------------------------------------------
@pytest.mark.parametrize("key, value, match", [
    ("mass", 0.0, "mass"), ("damping", -1.0, "damping"), ("stiffness", 0.0, "stiffness"),
    ("rising", [1.0, 0.0], "rising .* positive .* knot 2"),
    ("falling", [1.0, 2.0, -1.0, 1.0, 1.0], "falling .* positive .* knot 3"),
    ("rising", [1.0], "rising .* 2 to 64"), ("rising", [1.0] * (MAX_KNOTS + 1), "2 to 64"),
    ("falling", [1.0, 2.0], "falling .* as many knots as rising"),
    ("force_range", [1.0, 1.0], "force_range .* increasing"),
    ("force_range", [1.0, 2.0, 3.0], "force_range"), ("rising", [1.0, np.nan], "finite")])
def test_model_refusals_name_the_parameter(key, value, match):
    with pytest.raises((ValidationError, ValueError), match=match):
        _true(**{key: value})


def test_model_limits_are_accepted():
    two = DuhemOscillatorModel(1.0, 1.0, 1.0, [1e-12, 1.0], [1.0, 1e-12], [-1e-9, 1e-9],
                               1e-3, substeps=1)
    many = DuhemOscillatorModel(1.0, 1.0, 1.0, np.ones(MAX_KNOTS), np.ones(MAX_KNOTS),
                                [-1.0, 1.0], 1e-3, substeps=64)
    assert two.n_knots == 2 and many.n_knots == MAX_KNOTS
    np.testing.assert_allclose(many.knots, np.linspace(-1.0, 1.0, MAX_KNOTS))
    u = _force(300)
    assert np.all(np.isfinite(two(u))) and np.all(np.isfinite(many(u)))


def test_feedforward_tracks_a_smooth_reference():
    m = _true()
    t = np.arange(3000) * TS
    ref = 0.01 * np.sin(np.pi * np.minimum(t, 1.0) / 2) ** 2 * np.sin(2 * np.pi * 3.0 * t)
    y = m(m.feedforward(ref))
    assert _rms(y - ref) < 0.01 * _rms(ref)
    assert m.natural_frequency == pytest.approx(np.sqrt(1e4) / (2 * np.pi))


# -- registry, files, CLI -----------------------------------------------------------------------
def test_registry_entry_and_model_file_round_trip(tmp_path):
    fam = family("duhem-oscillator")
    assert fam.load("model") is DuhemOscillatorModel and fam.inverse == "none"
    assert fam.load("fit") is fit_duhem_oscillator and fam.size == "n_knots"
    assert "timed" in fam.tags and "candidate" not in fam.tags and fam.not_a_compensator
    for m in (_true(), _true(substeps=7, rising=np.linspace(1e4, 2e4, 5))):
        save_model(m, tmp_path / "m.json")
        back = load_model(tmp_path / "m.json")
        u = _force(500)
        assert type(back) is DuhemOscillatorModel and back == m
        assert np.array_equal(back(u), m(u))
    assert DuhemOscillatorModel.from_dict(_true().to_dict()) == _true()
    assert _true() != _true(falling=[5e3, 8e3, 1.5e4, 2.5e4, 3.1e4])


def test_export_refuses_the_duhem_oscillator_with_one_line(tmp_path, capsys):
    save_model(_true(), tmp_path / "m.json")
    assert main(["export", str(tmp_path / "m.json"), "--out", str(tmp_path / "c")]) == 2
    assert "got DuhemOscillatorModel, whose inverse is numerical (bisection) or absent" \
        in error_line(capsys)
    assert not (tmp_path / "c").exists()


def test_identify_writes_the_duhem_oscillator(tmp_path):
    m = _true()
    u = _force(3000)
    y = m(u)
    path = tmp_path / "rec.csv"
    t = np.arange(u.size) * TS
    path.write_text("t [s],u [N],y [m]\n" + "".join(
        f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), u.tolist(), y.tolist())))
    out = tmp_path / "duhem.json"
    assert main(["identify", str(path), "--model", "duhem-oscillator", "--operators", "6",
                 "--no-plot", "-o", str(out)]) == 0
    got = load_model(out)
    assert type(got) is DuhemOscillatorModel and got.n_knots == 6
    assert got.sample_time == pytest.approx(TS)
    assert _rms(got(u) - y) < 0.05 * _rms(y)
