"""The Hammerstein model over a static family (``hammerstein-static``, theory §17): the
composed kernel against hand calculations and against the static model with G = 1, streaming
== batch bitwise (mpi, gpi and the bisection-inverted kp), the exact compensator to round-off
from rest and from a moving state, the fit (recovery of its own class on another grid, its
static part fitted on a slow segment; the plain ``hammerstein`` cannot), refusals, the
registry and model files. Its input lag (``hammerstein-lag``): by hand and against S then G
on the lagged input, streaming == batch, the lead inverse, model files, the search of its
time constant (recovered on its own class, and on the MSMA the coil's plus the rate
dependence's) and its options from both sides."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hystcomp.errors import InversionError, ValidationError
from hystcomp.identification import fit_generalized_pi, fit_kp, fit_modified_pi
from hystcomp.identification import fit_hammerstein, fit_static_hammerstein
from hystcomp.model_io import load_model, save_model
from hystcomp.model_registry import family
from hystcomp.models import (HammersteinModel, KPModel, PIModel, RatePIModel,
                             StaticHammersteinInverse, StaticHammersteinModel, hysteron_grid)
from hystcomp.testing import check_model

TS = 1e-3
POLES = (0.9, 0.7)
A = np.array([-sum(POLES), POLES[0] * POLES[1]])          # (1 - 0.9 q^-1)(1 - 0.7 q^-1)
B = np.array([1.0 + A.sum()])                             # unit static gain, no zeros


def _sines(freqs, cycles=3, amp=0.45):
    """Concatenated sines about 0.5, ``cycles`` periods each, sampled at TS."""
    parts = [0.5 + amp * np.sin(2 * np.pi * f * np.arange(int(round(cycles / f / TS))) * TS)
             for f in freqs]
    return np.concatenate(parts)


def _kp(n_levels=8, seed=3) -> KPModel:
    """A KP model on a grid of ``n_levels`` over [0, 1], positive weights (invertible)."""
    alpha, beta, h = hysteron_grid((0.0, 1.0), n_levels)
    w = np.random.default_rng(seed).uniform(0.2, 1.0, alpha.size) / alpha.size
    return KPModel(alpha, beta, w, h, (0.0, 1.0), offset=0.1)


def _static_models():
    u = _sines([1.0, 3.0])
    y = _kp()(u)
    return {"kp": _kp(), "mpi": fit_modified_pi(u, y, n_plays=5).model,
            "gpi": fit_generalized_pi(u, y, n_operators=4).model}


STATICS = _static_models()


def _plant(static=None, a=A, b=B, offset=0.3) -> StaticHammersteinModel:
    return StaticHammersteinModel(_kp() if static is None else static, a, b, TS, offset)


# -- kernel -------------------------------------------------------------------------------------
def test_first_order_over_a_gain_by_hand():
    # S = 2u (a PI without plays), G = 0.5 / (1 - 0.5 q^-1), c = 1: w = 2u - 1,
    # g(k) = 0.5 g(k-1) + 0.5 w(k), y = g + 1; u = 1: w = 1, g = 0.5, 0.75, 0.875
    m = StaticHammersteinModel(PIModel(2.0, [0.5], [0.0]), [-0.5], [0.5], 0.1, 1.0)
    assert m([1.0, 1.0, 1.0]).tolist() == [1.5, 1.75, 1.875]
    # a zero: G = (0.25 + 0.25 q^-1) / (1 - 0.5 q^-1): g = 0.25, 0.25 * 0.5 + 0.5 = 0.625
    z = StaticHammersteinModel(PIModel(2.0, [0.5], [0.0]), [-0.5], [0.25, 0.25], 0.1, 1.0)
    assert z([1.0, 1.0]).tolist() == [1.25, 1.625]
    assert z.orders == (1, 2) and z.zeros.tolist() == [-1.0] and z.zero_radius == 1.0


@pytest.mark.parametrize("name", sorted(STATICS))
def test_without_dynamics_the_model_is_its_static_part(name):
    s = STATICS[name]
    x = _sines([2.0, 7.0], cycles=2, amp=0.4)
    m = StaticHammersteinModel(s, [], [1.0], TS, 0.25)
    np.testing.assert_allclose(m(x), s(x), rtol=0, atol=1e-14)
    assert m.n_state == s.n_state and m.n_static == s.n_state


@pytest.mark.parametrize("name", sorted(STATICS))
def test_output_is_g_filtering_the_static_output_independently(name):
    from scipy.signal import lfilter

    s = STATICS[name]
    x = _sines([2.0, 30.0], cycles=3, amp=0.4)
    m = _plant(s, A, [0.02, 0.01], offset=0.3)
    v = s(x)
    np.testing.assert_allclose(m(x), 0.3 + lfilter([0.02, 0.01], np.r_[1.0, A], v - 0.3),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(STATICS))
def test_conformance_and_streaming_in_chunks_equals_batch_bitwise(name):
    m = _plant(STATICS[name])
    x = _sines([3.0, 20.0], cycles=2, amp=0.4)
    assert "step_equals_batch" in check_model(m, x)
    whole = m(x)
    y1, s = m.run(x[:311])
    y2, _ = m.run(x[311:], s)
    stream = m.stream()
    stepped = np.array([stream.step(float(v)) for v in x[:200]])
    assert np.array_equal(np.concatenate((y1, y2)), whole)
    assert np.array_equal(stepped, whole[:200])
    inv = m.inverse()
    ref = whole
    istream = inv.stream(m.inverse_state())
    u_stream = np.array([istream.step(float(r)) for r in ref[:150]])
    assert np.array_equal(u_stream, inv(ref, m.inverse_state())[:150])


@pytest.mark.parametrize("name", sorted(STATICS))
def test_compensator_round_trip_from_rest_and_from_a_moving_state(name):
    m = _plant(STATICS[name])
    inv = m.inverse()
    assert isinstance(inv, StaticHammersteinInverse) and inv.inverse() == m
    assert inv.input_unit == m.output_unit and inv.sample_time == TS
    x = _sines([2.0, 15.0], cycles=2, amp=0.4)
    _, s = m.run(_sines([7.0], cycles=2, amp=0.3))
    for state in (None, s):
        y = m(x, state)
        u = inv(y, m.inverse_state(state))
        # the command that produced the output comes back (kp: to its bisection tolerance)
        assert np.max(np.abs(u - x)) <= (1e-10 if name == "kp" else 1e-12)
        assert np.max(np.abs(m(u, state) - y)) <= 1e-12


def test_refusals_name_the_parameter_and_value():
    with pytest.raises(ValidationError, match=r"a of StaticHammersteinModel must give stable "
                                              r"dynamics .* largest pole modulus 1\.1"):
        StaticHammersteinModel(_kp(), [-1.1], [-0.1], TS)
    with pytest.raises(ValidationError, match=r"b of StaticHammersteinModel must give unit "
                                              r"static gain.* got the static gain 2\.0"):
        StaticHammersteinModel(_kp(), [-0.5], [1.0], TS)
    with pytest.raises(ValidationError, match=r"sample_time of StaticHammersteinModel"):
        StaticHammersteinModel(_kp(), [-0.5], [0.5], 0.0)
    rate = RatePIModel(1.0, [0.1], [0.5], 0.01, sample_time=TS)
    with pytest.raises(TypeError, match=r"static of StaticHammersteinModel must be a "
                                        r"rate-independent forward model with an inverse .*"
                                        r"got RatePIModel"):
        StaticHammersteinModel(rate, [-0.5], [0.5], TS)
    # a zero on the unit circle: a model, but no stable compensator (limit from both sides)
    on = StaticHammersteinModel(_kp(), [-0.5], [0.25, 0.25], TS)
    assert not on.is_invertible()
    with pytest.raises(InversionError, match=r"StaticHammersteinModel is not compensable: .*"
                                             r"largest zero modulus 1\.0"):
        on.inverse()
    inside = StaticHammersteinModel(_kp(), [-0.5], [0.25 + 1e-9, 0.25 - 1e-9], TS)
    assert inside.is_invertible()


# -- fit ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def record():
    """The own-class plant (KP on an 8-level grid, G with poles 0.9 and 0.7) on a slow
    segment then fast ones, with measurement noise."""
    u = np.concatenate((_sines([0.5], cycles=2), _sines([5.0, 20.0, 40.0], cycles=4)))
    y = _plant()(u) + 1e-3 * np.random.default_rng(11).standard_normal(u.size)
    return u, y, int(round(2 / 0.5 / TS))


def test_fit_recovers_its_own_class_on_another_grid(record):
    u, y, slow = record
    static = fit_kp(u[:slow], y[:slow], n_levels=12).model          # the truth has 8 levels
    res = fit_static_hammerstein(u, y, static=static, sample_time=TS)
    m = res.model
    assert m.static is static and m.orders == (2, 1)
    np.testing.assert_allclose(np.sort(m.poles.real), np.sort(POLES), atol=0.03)
    assert res.settings["fit_rmse"] < 0.8 * res.settings["start_rmse"]   # output error < ARX
    # held out: a rate between the trained ones, against the truth's noise-free output
    x = _sines([10.0, 30.0], cycles=3)
    truth = _plant()(x)
    err = np.sqrt(np.mean((m(x) - truth) ** 2)) / np.ptp(truth)
    static_err = np.sqrt(np.mean((static(x) - truth) ** 2)) / np.ptp(truth)
    # the classical PI Hammerstein fitted to the same record (its own fit check refuses it:
    # its output leaves the measured range)
    classical = fit_hammerstein(u, y, n_operators=10, sample_time=TS, check=False).model
    classical_err = np.sqrt(np.mean((classical(x) - truth) ** 2)) / np.ptp(truth)
    # measured: 0.0166 against the static part's 0.307 and the classical PI's 0.091
    assert err < 0.03 and err < 0.1 * static_err and err < 0.3 * classical_err
    # open-loop tracking through the compensator at 10 Hz, after the start from rest
    ref = 0.39 + 0.1 * np.sin(2 * np.pi * 10.0 * np.arange(2000) * TS)
    track = _plant()(m.inverse()(ref, m.inverse_state()))
    static_track = _plant()(static.inverse()(ref, static.inverse_state()))
    e, e_static = (np.max(np.abs(t[500:] - ref[500:])) / np.ptp(ref)
                   for t in (track, static_track))
    assert e < 0.1 and e < 0.3 * e_static   # measured: 0.061 against 0.325


def test_fit_of_the_base_family_and_the_orders(record):
    u, y, _ = record
    res = fit_static_hammerstein(u, y, base="mpi", static_size=6, na=1, nb=2, sample_time=TS)
    m = res.model
    assert type(m.static).__name__ == "ModifiedPIModel" and m.orders == (1, 2)
    assert m.pole_radius < 0.9999 and m.zero_radius < 0.99 and m.is_invertible()
    assert res.settings["static"] == "mpi" and res.settings["na"] == 1
    # no poles and one coefficient: G = 1, the fit has nothing to refine
    flat = fit_static_hammerstein(u, y, static=res.model.static, na=0, nb=1, sample_time=TS)
    assert flat.model.b.tolist() == [1.0] and flat.settings["evaluations"] == 0


def test_fit_refusals(record):
    u, y, _ = record
    with pytest.raises(ValidationError, match=r"base of fit_static_hammerstein must be a "
                                              r"rate-independent forward family with an "
                                              r"inverse; got 'rate-pi'"):
        fit_static_hammerstein(u, y, base="rate-pi", sample_time=TS)
    with pytest.raises(ValidationError, match=r"nb of fit_static_hammerstein"):
        fit_static_hammerstein(u, y, nb=0, sample_time=TS)
    with pytest.raises(ValidationError, match=r"max_zero_radius of fit_static_hammerstein"):
        fit_static_hammerstein(u, y, max_zero_radius=1.0, sample_time=TS)
    with pytest.raises(TypeError, match=r"static of fit_static_hammerstein must be"):
        fit_static_hammerstein(u, y, static=HammersteinModel(1.0, [0.1], [0.2], [-0.5], [0.5],
                                                              TS), sample_time=TS)


# -- registry and model files ----------------------------------------------------------------------
def test_registry_entry_and_model_file_round_trip(tmp_path):
    fam = family("hammerstein-static")
    assert fam.load("model") is StaticHammersteinModel
    assert fam.load("inverse_model") is StaticHammersteinInverse
    assert "timed" in fam.tags and fam.fit_takes("static")
    for name, s in STATICS.items():
        m = _plant(s, A, [0.02, 0.01])
        save_model(m, tmp_path / f"{name}.json")
        back = load_model(tmp_path / f"{name}.json")
        x = _sines([9.0], cycles=2)
        assert back == m and np.array_equal(back(x), m(x))
        doc = json.loads((tmp_path / f"{name}.json").read_text())
        assert doc["static"]["model_type"] == s.model_type and doc["b"] == [0.02, 0.01]
    doc["static"]["model_type"] = "NoSuchModel"
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    from hystcomp.errors import DataFileError

    with pytest.raises(DataFileError, match=r"static\.model_type.*got 'NoSuchModel'"):
        load_model(tmp_path / "bad.json")


# -- the input lag (hammerstein-lag) ---------------------------------------------------------------
TAU = 2e-3   # s: lambda = exp(-0.5) at TS


def _lagged(u, tau=TAU):
    """L[u] by its recursion x(k) = lam x(k-1) + (1 - lam) u(k) from rest, written out."""
    lam, x, out = np.exp(-TS / tau), 0.0, np.empty(len(u))
    for k, v in enumerate(u):
        x = lam * x + (1 - lam) * v
        out[k] = x
    return out


def test_input_lag_by_hand_and_against_the_model_on_the_lagged_input():
    # S = 2u, G = 1, c = 0, lambda = 0.5 (tau = TS / ln 2): x = 0.5, 0.75; y = 2x
    pi = PIModel(2.0, [0.5], [0.0])
    m = StaticHammersteinModel(pi, [], [1.0], TS, input_time_constant=TS / np.log(2.0))
    np.testing.assert_allclose(m([1.0, 1.0]), [1.0, 1.5], rtol=0, atol=1e-15)
    n_pi = StaticHammersteinModel(pi, [], [1.0], TS).n_state
    assert m.n_state == n_pi + 1 and m.n_static == n_pi
    assert m.input_lag == pytest.approx(0.5, rel=1e-15)
    x = _sines([2.0, 30.0], cycles=2, amp=0.4)
    for name, s in STATICS.items():
        lagged = StaticHammersteinModel(s, A, B, TS, 0.3, input_time_constant=TAU)
        np.testing.assert_allclose(lagged(x), _plant(s)(_lagged(x)), rtol=0, atol=1e-12)
        # tau = 0 is the model without the lag: same state, same outputs bitwise
        plain = StaticHammersteinModel(s, A, B, TS, 0.3, input_time_constant=0.0)
        assert plain == _plant(s) and plain.n_state == _plant(s).n_state
        assert np.array_equal(plain(x), _plant(s)(x)) and plain.input_lag == 0.0
        assert lagged.n_state == plain.n_state + 1 and lagged.n_static == s.n_state


@pytest.mark.parametrize("name", sorted(STATICS))
def test_input_lag_streaming_equals_batch_and_its_lead_inverts_it(name):
    m = StaticHammersteinModel(STATICS[name], A, B, TS, 0.3, input_time_constant=TAU)
    x = _sines([3.0, 20.0], cycles=2, amp=0.4)
    assert "step_equals_batch" in check_model(m, x)
    whole = m(x)
    y1, s = m.run(x[:311])
    y2, _ = m.run(x[311:], s)
    stream = m.stream()
    assert np.array_equal(np.concatenate((y1, y2)), whole)
    assert np.array_equal([stream.step(float(v)) for v in x[:200]], whole[:200])
    inv = m.inverse()
    assert inv.input_time_constant == TAU and inv.inverse() == m
    istream = inv.stream(m.inverse_state())
    assert np.array_equal([istream.step(float(r)) for r in whole[:150]],
                          inv(whole, m.inverse_state())[:150])
    _, moved = m.run(_sines([7.0], cycles=2, amp=0.3))
    for state in (None, moved):
        y = m(x, state)
        u = inv(y, m.inverse_state(state))
        # kp: its bisection tolerance times the lead's 1 / (1 - lambda) = 2.5
        assert np.max(np.abs(u - x)) <= (1e-10 if name == "kp" else 1e-12)
        assert np.max(np.abs(m(u, state) - y)) <= 1e-12   # the model of the inverse


def test_input_lag_refusals_and_model_file(tmp_path):
    with pytest.raises(ValidationError, match=r"input_time_constant of StaticHammersteinModel "
                                              r"must be >= 0.*-0\.001"):
        StaticHammersteinModel(_kp(), A, B, TS, input_time_constant=-1e-3)
    m = StaticHammersteinModel(_kp(), A, B, TS, 0.3, input_time_constant=TAU)
    assert "input_time_constant=0.002" in repr(m)
    save_model(m, tmp_path / "lag.json")
    back = load_model(tmp_path / "lag.json")
    assert back == m and back.input_time_constant == TAU
    # a file written before the lag existed has none
    doc = json.loads((tmp_path / "lag.json").read_text())
    del doc["input_time_constant"]
    (tmp_path / "old.json").write_text(json.dumps(doc))
    assert load_model(tmp_path / "old.json") == _plant(_kp())


@pytest.fixture(scope="module")
def lag_record():
    """The own class behind the 2 ms lag, then a one-pole G (0.5: faster than the lag, so
    that the slow segment's loop is S's behind the lag), noise-free, on a slow segment then
    fast ones, from rest at the bottom of the range; its offset the level the fit takes for c
    (S's output at the first lagged sample)."""
    u = np.concatenate([0.5 - 0.45 * np.cos(2 * np.pi * f * TS * np.arange(round(n / f / TS)))
                        for f, n in ((0.5, 2), (5.0, 4), (20.0, 4), (40.0, 4))])
    c = float(_kp()(_lagged(u))[0])
    truth = StaticHammersteinModel(_kp(), [-0.5], [0.5], TS, c, input_time_constant=TAU)
    return u, truth(u), truth


def test_fit_recovers_a_known_input_lag_and_dynamics(lag_record):
    u, y, truth = lag_record
    # S known: tau to the search's 1 % in ln(tau), G's pole with it
    res = fit_static_hammerstein(u, y, static=_kp(), input_time_constant=None, na=1,
                                 sample_time=TS)
    assert res.settings["input_time_constant"] == pytest.approx(TAU, rel=0.02)
    np.testing.assert_allclose(res.model.poles, [0.5], atol=2e-3)
    assert res.settings["time_constant_range"] == [0.0, 0.01 * u.size * TS]
    assert res.settings["time_constants"] > 9     # the grid (9 values) and the refinement
    # S refitted on the lagged input's slow segment (every 2nd sample), on another grid (12
    # levels against the truth's 8)
    slow = slice(0, 4000, 2)
    refit = fit_static_hammerstein(u, y, static_size=12, static_rows=slow,
                                   input_time_constant=None, sample_time=TS)
    # measured: 2.46 ms (S fitted on the slow loop keeps some of the lag's loop)
    assert refit.settings["input_time_constant"] == pytest.approx(TAU, rel=0.3)
    expected = fit_kp(_lagged(u, refit.settings["input_time_constant"])[slow], y[slow],
                      n_levels=12).model      # S: the KP fit to the lagged slow rows
    np.testing.assert_allclose(refit.model.static(u), expected(u), rtol=0, atol=1e-9)
    # without the lag the same fit is worse on the record and held out
    plain = fit_static_hammerstein(u, y, static_size=12, static_rows=slow, sample_time=TS)
    assert plain.settings["input_time_constant"] == 0.0 and plain.model.input_lag == 0.0
    x = _sines([10.0, 30.0], cycles=3)
    err = [np.sqrt(np.mean((r.model(x) - truth(x)) ** 2)) for r in (refit, plain)]
    # measured: fit RMSE 0.0021 against 0.0118, held out 0.0046 against 0.0123
    assert refit.settings["fit_rmse"] < 0.3 * plain.settings["fit_rmse"]
    assert err[0] < 0.5 * err[1]


def test_fit_input_lag_options_from_both_sides(lag_record):
    u, y, _ = lag_record
    # a fixed lag is taken as given; a range whose top is below the truth ends at it
    fixed = fit_static_hammerstein(u, y, static=_kp(), input_time_constant=1e-3,
                                   sample_time=TS)
    assert fixed.settings["input_time_constant"] == 1e-3
    assert fixed.settings["time_constants"] == 1
    low = fit_static_hammerstein(u, y, static=_kp(), input_time_constant=None,
                                 time_constant_range=(0.0, 1e-3), sample_time=TS)
    assert low.settings["input_time_constant"] == pytest.approx(1e-3, rel=0.02)
    high = fit_static_hammerstein(u, y, static=_kp(), input_time_constant=None,
                                  time_constant_range=(3e-3, 0.1), sample_time=TS)
    assert high.settings["input_time_constant"] == pytest.approx(3e-3, rel=0.02)
    with pytest.raises(ValidationError, match=r"input_time_constant of fit_static_hammerstein"):
        fit_static_hammerstein(u, y, static=_kp(), input_time_constant=-1.0, sample_time=TS)
    with pytest.raises(ValidationError, match=r"time_constant_range of fit_static_hammerstein"):
        fit_static_hammerstein(u, y, static=_kp(), input_time_constant=None,
                               time_constant_range=(1e-3, 1e-4), sample_time=TS)
    with pytest.raises(ValidationError, match=r"static_rows of fit_static_hammerstein must "
                                              r"select at least 2 samples .*slice\(0, 1, None\)"):
        fit_static_hammerstein(u, y, static_rows=slice(0, 1), sample_time=TS)
    with pytest.raises(TypeError, match=r"static_rows of fit_static_hammerstein must be a "
                                        r"slice; got list"):
        fit_static_hammerstein(u, y, static_rows=[0, 1, 2], sample_time=TS)


def test_fit_on_the_msma_finds_its_lags_before_the_hysteresis():
    """On the MSMA with its rate dependence (another class: a 1 ms coil lag, KP switching
    fields moving by rate_weight |dB/dt|, 400 Hz mechanics), the fitted input lag is near the
    coil's 1 ms plus rate_weight 0.25 ms (to first order both delay the field the hysteresis
    sees), and the lag fits the record better than the same model without it."""
    from hystcomp.experiments import multirate_excitation, record
    from hystcomp.plants import MSMAActuator

    plant = MSMAActuator(sample_time=1e-4, noise_rms=0.0, rate_weight=2.5e-4)
    data = record(plant, multirate_excitation(plant.input_range, 1e-4,
                                              frequencies=[2.0, 10.0, 40.0], periods=2))
    slow = slice(0, 10000, 4)     # every 4th sample of the 2 Hz segment's 2 periods
    lag = fit_static_hammerstein(data.u, data.y, static_size=10, static_rows=slow,
                                 input_time_constant=None, sample_time=1e-4, check=False)
    plain = fit_static_hammerstein(data.u, data.y, static_size=10, static_rows=slow,
                                   sample_time=1e-4, check=False)
    tau = lag.settings["input_time_constant"]
    assert 1.0e-3 < tau < 1.5e-3      # measured: 1.27 ms
    # measured: 0.0090 against 0.0139 mm
    assert lag.settings["fit_rmse"] < 0.75 * plain.settings["fit_rmse"]



def test_lag_fit_of_20000_samples_takes_under_5_s():
    """The issue's budget for the lagged family's fit (tau searched, S the default kp at 20
    levels refitted on the slowest segment), on 20,000 samples of the MSMA at 2, 20 and 5 Hz
    (three periods each, the 5 Hz part cut): measured 1.3-1.5 s on the idle machine. The lag
    stays near coil + rate_weight (1.25 ms; measured 1.61 ms with 20 kp levels)."""
    from hystcomp.experiments import multirate_excitation, record
    from hystcomp.plants import MSMAActuator

    plant = MSMAActuator(sample_time=1e-4, noise_rms=0.0, rate_weight=2.5e-4)
    data = record(plant, multirate_excitation(plant.input_range, 1e-4,
                                              frequencies=[2.0, 20.0, 5.0], periods=3))
    assert data.u.size > 20_000
    u, y = data.u[:20_000], data.y[:20_000]
    res = fit_static_hammerstein(u, y, input_time_constant=None, sample_time=1e-4)
    assert res.settings["fit_seconds"] < 5.0
    assert 1.0e-3 < res.settings["input_time_constant"] < 2.0e-3

def test_registry_entry_of_the_lagged_family():
    fam = family("hammerstein-lag")
    assert fam.load("model") is StaticHammersteinModel and "timed" in fam.tags
    assert fam.options == {"input_time_constant": None} and fam.fit_takes("static")


def _lag_plant_record(freqs_periods, pole=0.7):
    """The own class behind the 2 ms lag with a one-pole G of ``pole`` (0.7: a 2.8 ms time
    constant, slow enough to open the fast loops), noise-free, on raised-cosine segments at
    the given ``(frequency, periods)`` from rest at the bottom of the range."""
    u = np.concatenate([0.5 - 0.45 * np.cos(2 * np.pi * f * TS * np.arange(round(n / f / TS)))
                        for f, n in freqs_periods])
    c = float(_kp()(_lagged(u))[0])
    truth = StaticHammersteinModel(_kp(), [-pole], [1.0 - pole], TS, c, input_time_constant=TAU)
    return u, truth(u)


def test_fit_default_static_rows_are_the_slowest_rate_segment():
    """Without ``static_rows`` S is fitted on the slowest rate segment of a record at several
    rates (2 Hz, then 25 and 50 Hz loops, whose dynamics after S open the loop S would
    otherwise absorb), with its history before it, on every 2nd sample (its half-period of
    250 samples keeps 100 at stride 2, not at 3); the whole window, the former default,
    biases the lag."""
    u, y = _lag_plant_record(((2.0, 2), (25.0, 10), (50.0, 25)))
    new = fit_static_hammerstein(u, y, static_size=12, input_time_constant=None,
                                 sample_time=TS)
    whole = fit_static_hammerstein(u, y, static_size=12, static_rows=slice(0, u.size),
                                   input_time_constant=None, sample_time=TS)
    # measured: 2.24 ms against 4.22 ms on the whole window (truth 2 ms)
    assert new.settings["input_time_constant"] == pytest.approx(TAU, rel=0.3)
    assert whole.settings["input_time_constant"] > 1.8 * TAU
    # S is the KP fit on every 2nd sample of the 2 Hz segment: its 2 periods (1000 samples)
    # end at the 2 Hz segment's last turning point, the 1000th sample (a maximum)
    tau = new.settings["input_time_constant"]
    expected = fit_kp(_lagged(u, tau)[::2], y[::2], n_levels=12, stop=500).model
    np.testing.assert_allclose(new.model.static(u), expected(u), rtol=0, atol=1e-9)
    # the slow segment after fast ones: S is fitted on it (from the 25 Hz segment's end, its
    # 10 periods of 40 samples, a minimum) with the fast loops as its history, all at stride 2
    v, z = _lag_plant_record(((25.0, 10), (2.0, 3)))
    late = fit_static_hammerstein(v, z, static_size=12, input_time_constant=TAU,
                                  sample_time=TS)
    s_late = fit_kp(_lagged(v)[::2], z[::2], n_levels=12, start=200, stop=950).model
    np.testing.assert_allclose(late.model.static(v), s_late(v), rtol=0, atol=1e-9)


def test_fit_default_static_rows_on_one_rate_are_the_window_bitwise():
    # one rate (2 Hz): the window, as before (the same fit as naming all its rows); in a
    # sub-window, S is the fit on it with the history before it
    u, y = _lag_plant_record(((2.0, 3),))
    default = fit_static_hammerstein(u, y, static_size=12, input_time_constant=None,
                                     sample_time=TS)
    named = fit_static_hammerstein(u, y, static_size=12, input_time_constant=None,
                                   sample_time=TS, static_rows=slice(0, u.size))
    assert default.model == named.model
    assert np.array_equal(default.model(u), named.model(u))
    sub = fit_static_hammerstein(u, y, static_size=12, input_time_constant=TAU, start=250,
                                 stop=1250, sample_time=TS)
    s_sub = fit_kp(_lagged(u), y, n_levels=12, start=250, stop=1250).model
    np.testing.assert_allclose(sub.model.static(u), s_sub(u), rtol=0, atol=1e-9)
