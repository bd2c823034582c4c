"""Modified PI, generalized PI, Preisach and KP models: definitions, exact inverses, kernels."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hystcomp.contract import Kernel
from hystcomp.errors import DataFileError, InversionError, ValidationError
from hystcomp.models import (BisectionInverse, DeadZoneSuperposition, GeneralizedPIInverse,
                             GeneralizedPIModel, KPModel, ModifiedPIInverse, ModifiedPIModel,
                             PIModel, PreisachModel, hysteron_grid)

from .strategies import admissible_pi_models, signals


# -- strategies -----------------------------------------------------------------------------
@st.composite
def dead_zone_sets(draw) -> DeadZoneSuperposition:
    """Invertible S: random thresholds each side, every outward slope >= 0.05."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    m_left, m_right = draw(st.integers(0, 4)), draw(st.integers(0, 4))
    d = np.concatenate((-np.cumsum(rng.uniform(0.1, 1.0, m_left))[::-1], [0.0],
                        np.cumsum(rng.uniform(0.1, 1.0, m_right))))
    slopes = rng.uniform(0.05, 2.0, d.size)  # W_j, outward
    c = m_left
    w = slopes.copy()
    w[c + 1:] = np.diff(slopes[c:])
    w[:c] = slopes[:c] - slopes[1:c + 1]
    return DeadZoneSuperposition(d, w)


@st.composite
def modified_pi_models(draw) -> ModifiedPIModel:
    g = draw(admissible_pi_models(max_n=12))
    s = draw(dead_zone_sets())
    c = draw(st.floats(-1, 1))
    return ModifiedPIModel(g.p0, g.thresholds, g.weights, s.thresholds, s.weights, g.offset, c)


@st.composite
def generalized_pi_models(draw) -> GeneralizedPIModel:
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(1, 10))
    r = np.cumsum(rng.uniform(0.05, 0.4, n))
    # |a1 x| stays below about 2 on the test signals: gamma^-1 keeps a moderate slope there
    env = (rng.uniform(2.0, 6.0), rng.uniform(0.02, 0.08), rng.uniform(-0.3, 0.3),
           rng.uniform(-1, 1))
    return GeneralizedPIModel(rng.uniform(0.2, 1.0), r, rng.uniform(0, 1, n),
                              rng.uniform(-1, 1), loading=env)


def _assert_inverse_exact(m, x: np.ndarray, seed: int) -> None:
    """Run ``m`` to a random split of ``x``, then invert the rest from the matching state."""
    k = np.random.default_rng(seed).integers(1, x.size)
    _, state = m.run(x[:k])
    y, _ = m.run(x[k:], state)
    x_back, _ = m.inverse().run(y, m.inverse_state(state))
    np.testing.assert_allclose(x_back, x[k:], atol=1e-9, rtol=0)


# -- dead zones and the modified PI ------------------------------------------------------------
def test_dead_zone_values_from_the_definition():
    s = DeadZoneSuperposition([-1.0, 0.0, 2.0], [0.5, 1.0, -0.25])
    # v = -3: 0.5 * min(-3 + 1, 0) + 1 * (-3) + (-0.25) * max(-3 - 2, 0) = -1 - 3 = -4
    # v = 3:  0 + 3 - 0.25 * 1 = 2.75
    assert s(np.array([-3.0, 0.5, 3.0])).tolist() == [-4.0, 0.5, 2.75]
    # outward slopes: W_-1 = 1 + 0.5, W_0 = 1, W_1 = 1 - 0.25
    assert s.outward_slopes.tolist() == [1.5, 1.0, 0.75]


@settings(max_examples=40)
@given(dead_zone_sets(), st.integers(0, 2**32 - 1))
def test_dead_zone_inverse_is_an_involution_and_inverts(s, seed):
    v = np.random.default_rng(seed).uniform(-6, 6, 200)
    inv = s.inverse()
    np.testing.assert_allclose(inv(s(v)), v, atol=1e-9)
    back = inv.inverse()
    np.testing.assert_allclose(back.thresholds, s.thresholds, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(back.weights, s.weights, rtol=1e-10, atol=1e-12)


def test_dead_zone_refuses_a_non_invertible_set_naming_the_slope():
    s = DeadZoneSuperposition([0.0, 1.0], [1.0, -1.0])  # flat beyond 1: W_1 = 0
    with pytest.raises(InversionError, match=r"outward slope W_j .* must be > 0; got W = 0.0 "
                                             r"at d = 1.0"):
        s.inverse()
    with pytest.raises(ValidationError, match="must contain 0 exactly once"):
        DeadZoneSuperposition([-1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValidationError, match="strictly increasing"):
        DeadZoneSuperposition([0.0, 2.0, 1.0], [1.0, 1.0, 1.0])


def test_modified_pi_is_dead_zones_of_the_play_pi():
    m = ModifiedPIModel(1.0, [0.5], [0.5], [0.0, 1.0], [1.0, -0.5], play_offset=0.1, offset=0.2)
    x = np.array([0.0, 2.0, 0.0, 1.0])
    gamma = PIModel(1.0, [0.5], [0.5], 0.1)(x)
    expected = gamma - 0.5 * np.maximum(gamma - 1.0, 0.0) + 0.2
    np.testing.assert_array_equal(m(x), expected)


@settings(max_examples=40)
@given(modified_pi_models(), signals(min_size=2, max_size=300), st.integers(0, 2**32 - 1))
def test_modified_pi_inverse_is_exact_from_a_reached_state(m, x, seed):
    _assert_inverse_exact(m, x, seed)


def test_modified_pi_inverse_round_trip_and_errors():
    m = ModifiedPIModel(1.0, [0.5], [0.5], [-1.0, 0.0, 1.0], [0.5, 1.0, -0.5])
    inv = m.inverse()
    assert isinstance(inv, ModifiedPIInverse)
    back, orig = inv.inverse().to_dict(), m.to_dict()
    for key in ("p0", "thresholds", "weights", "dead_zone_thresholds", "dead_zone_weights"):
        np.testing.assert_allclose(back[key], orig[key], rtol=1e-12, atol=1e-15)
    bad = ModifiedPIModel(1.0, [0.5], [-1.5], [0.0], [1.0])  # P_1 = -0.5
    with pytest.raises(InversionError, match="cumulative slope"):
        bad.inverse()
    assert not bad.is_invertible()


# -- generalized PI ---------------------------------------------------------------------------------
def test_generalized_play_with_equal_envelopes_is_a_play_of_the_envelope():
    env = (2.0, 0.7, 0.1, 0.3)
    m = GeneralizedPIModel(0.5, [0.2, 0.6], [0.3, 0.4], 0.1, loading=env)
    x = np.random.default_rng(1).normal(size=300).cumsum() * 0.2
    g = 2.0 * np.tanh(0.7 * x + 0.1) + 0.3
    np.testing.assert_allclose(m(x), PIModel(0.5, [0.2, 0.6], [0.3, 0.4], 0.1)(g), atol=1e-14)


def test_generalized_play_follows_each_envelope_on_its_branch():
    m = GeneralizedPIModel(0.0, [0.1], [1.0], loading=(1.0, 1.0, 0.0, 0.0),
                           unloading=(1.0, 1.0, 0.5, 0.0), input_range=(-3, 3))
    up = np.linspace(-3, 3, 50)
    y_up, s = m.run(up)
    np.testing.assert_allclose(y_up[-10:], np.tanh(up[-10:]) - 0.1, atol=1e-15)
    down = np.linspace(3, -3, 50)
    y_dn, _ = m.run(down, s)
    np.testing.assert_allclose(y_dn[-10:], np.tanh(down[-10:] + 0.5) + 0.1, atol=1e-15)


@settings(max_examples=40)
@given(generalized_pi_models(), signals(min_size=2, max_size=300), st.integers(0, 2**32 - 1))
def test_generalized_pi_inverse_is_exact_for_equal_envelopes(m, x, seed):
    assert isinstance(m.inverse(), GeneralizedPIInverse)
    _assert_inverse_exact(m, x, seed)


def test_generalized_pi_numerical_inverse_reproduces_the_output():
    m = GeneralizedPIModel(0.5, [0.1, 0.3], [0.4, 0.3], 0.1, loading=(2.0, 0.5, 0.1, 0.2),
                           unloading=(2.2, 0.4, 0.3, 0.1), input_range=(-4.0, 4.0))
    x = np.clip(np.random.default_rng(3).normal(size=800).cumsum() * 0.1, -4, 4)
    y, state = m.run(x[:400])
    y_tail, _ = m.run(x[400:], state)
    inv = m.inverse()
    assert isinstance(inv, BisectionInverse)
    x_back, _ = inv.run(y_tail, m.inverse_state(state, last_input=x[399]))
    # flat parts make x not unique; the model reproduces the target to the bisection tolerance
    np.testing.assert_allclose(m(x_back, state), y_tail, atol=1e-9)


def test_generalized_pi_bad_input_messages():
    with pytest.raises(ValidationError, match=r"loading of GeneralizedPIModel must have a0 > 0 "
                                              r"and a1 > 0"):
        GeneralizedPIModel(1.0, [0.1], [1.0], loading=(1.0, -1.0, 0.0, 0.0))
    with pytest.raises(ValidationError, match=r"weights of GeneralizedPIModel must be >= 0, otherwise"):
        GeneralizedPIModel(1.0, [0.1], [-1.0], loading=(1.0, 1.0, 0.0, 0.0))
    m = GeneralizedPIModel(1.0, [0.1], [1.0], loading=(1.0, 1.0, 0.0, 0.0),
                           unloading=(1.0, 2.0, 0.0, 0.0))
    with pytest.raises(ValidationError, match="input_range of GeneralizedPIModel is needed"):
        m.inverse()
    with pytest.raises(InversionError, match="p0 must be > 0"):
        GeneralizedPIModel(0.0, [0.1], [1.0], loading=(1.0, 1.0, 0.0, 0.0)).inverse()


# -- Preisach and KP -----------------------------------------------------------------------------
def test_hysteron_grid_is_cell_centred():
    a, b, h = hysteron_grid((0.0, 1.0), 4)
    assert h == 0.25
    assert sorted(set(a.tolist())) == [0.125, 0.375, 0.625, 0.875]
    assert a.size == 10 and np.all(a >= b)


def test_relay_and_ramp_hysterons_from_the_definition():
    p = PreisachModel([0.6], [0.3], [1.0], (0.0, 1.0), linear=0.5)
    # up at u >= 0.6, down at u <= 0.3, memory in between
    assert p([0.5, 0.6, 0.4, 0.3, 0.4]).tolist() == [0.25, 1.3, 1.2, 0.15, 0.2]
    k = KPModel([0.6], [0.3], [1.0], ramp_width=0.2, input_range=(0.0, 1.0))
    # rises over [0.5, 0.7], falls over [0.2, 0.4]
    np.testing.assert_allclose(k([0.55, 0.7, 0.45, 0.3, 0.25, 0.6]),
                               [0.25, 1.0, 1.0, 0.5, 0.25, 0.5], atol=1e-15)


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["kp", "preisach"]),
       st.integers(3, 14))
def test_hysteron_inverse_is_exact_to_the_bisection_tolerance(seed, kind, n_levels):
    rng = np.random.default_rng(seed)
    a, b, h = hysteron_grid((-1.0, 2.0), n_levels)
    w = rng.uniform(0, 1, a.size)
    linear = rng.uniform(0.05, 1.0)
    m = (KPModel(a, b, w, h, (-1.0, 2.0), linear=linear, offset=0.3) if kind == "kp" else
         PreisachModel(a, b, w, (-1.0, 2.0), linear=linear, offset=0.3))
    u = np.clip(0.5 + rng.normal(size=500).cumsum() * 0.1, -1.0, 2.0)
    _, state = m.run(u[:200])
    y, _ = m.run(u[200:], state)
    inv = m.inverse()
    u_back, _ = inv.run(y, m.inverse_state(state, last_input=u[199]))
    # each solve is within tol; a solution off by tol moves the memory of the ramps (slope
    # <= sum(w)/a) against the reversible slope `linear`, which bounds the propagated error
    gain = 1.0 + (w.sum() / h if kind == "kp" else 0.0) / linear
    np.testing.assert_allclose(u_back, u[200:], atol=4 * gain * inv.tolerance, rtol=0)


def test_bisection_least_motion_on_flat_parts_and_clipping():
    m = KPModel([0.5], [0.5], [1.0], ramp_width=0.2, input_range=(0.0, 1.0))  # flat outside
    u, _ = m.inverse().run([0.5, 0.0, 0.0, 2.0, 1.0, -1.0])
    # y = 0.5 at u = 0.5; y = 0 reached first at u = 0.4 (largest root when falling); staying
    # at 0 costs no motion; y = 2 is unreachable: clipped to the maximum 1, first reached at
    # u = 0.6 (the input does not run on to the end of the range); y = 1 needs no motion;
    # y = -1 is clipped to 0, last reached at u = 0.4 on the way down
    np.testing.assert_allclose(u, [0.5, 0.4, 0.4, 0.6, 0.6, 0.4], atol=1e-10)


def test_hysteron_models_bad_input_messages():
    with pytest.raises(ValidationError, match=r"weights \(density\) of KPModel must be >= 0.* "
                                              r"got weights\[0\] = -1.0"):
        KPModel([0.5], [0.4], [-1.0], ramp_width=0.1, input_range=(0, 1))
    with pytest.raises(ValidationError, match=r"alpha >= beta; got alpha\[0\] = 0.3 < beta"):
        PreisachModel([0.3], [0.4], [1.0], (0, 1))
    with pytest.raises(ValidationError, match="input_range of PreisachModel must satisfy low "
                                              "< high"):
        PreisachModel([0.3], [0.2], [1.0], (1, 0))
    with pytest.raises(ValidationError, match="ramp_width of KPModel must be > 0"):
        KPModel([0.5], [0.4], [1.0], ramp_width=0.0, input_range=(0, 1))
    with pytest.raises(ValidationError, match="n_levels of hysteron_grid must be >= 2"):
        hysteron_grid((0, 1), 1)
    m = KPModel([0.5], [0.4], [1.0], ramp_width=0.1, input_range=(0, 1))
    with pytest.raises(ValidationError, match=r"last_input of KPModel must be <= 1"):
        m.inverse_state(last_input=2.0)
    with pytest.raises(ValidationError, match="tolerance of BisectionInverse must be > 0"):
        m.inverse(tolerance=0.0)


# -- the contract: one kernel for step, run and chunks; files -----------------------------------
def _all_models():
    a, b, h = hysteron_grid((0.0, 1.0), 6)
    w = np.linspace(0.1, 1.0, a.size)
    mpi = ModifiedPIModel(1.0, [0.1, 0.3], [0.5, 0.2], [-0.5, 0.0, 0.4], [0.4, 1.0, -0.3],
                          0.05, 0.1)
    gpi = GeneralizedPIModel(0.5, [0.05, 0.2], [0.4, 0.3], 0.1, loading=(2.0, 1.0, 0.0, 0.0))
    gpi2 = GeneralizedPIModel(0.5, [0.05, 0.2], [0.4, 0.3], 0.1, loading=(2.0, 1.0, 0.0, 0.0),
                              unloading=(2.0, 1.2, 0.1, 0.0), input_range=(0.0, 1.0))
    kp = KPModel(a, b, w, h, (0.0, 1.0), linear=0.1)
    pre = PreisachModel(a, b, w, (0.0, 1.0), linear=0.1)
    models = [mpi, gpi, gpi2, kp, pre]
    return models + [mpi.inverse(), gpi.inverse(), gpi2.inverse(), kp.inverse(), pre.inverse()]


@pytest.mark.parametrize("model", _all_models(), ids=lambda m: type(m).__name__)
def test_batch_step_and_chunks_agree_bitwise_and_files_round_trip(model):
    x = 0.5 + 0.3 * np.sin(np.linspace(0, 12, 120)) * np.linspace(1, 0.2, 120)
    y, final = model.run(x)
    s = model.initial_state()
    stepped = []
    for v in x:
        out, s = model.step(float(v), s)
        stepped.append(out)
    assert np.array_equal(np.array(stepped), y) and np.array_equal(s, final)
    y1, s1 = model.run(x[:37])
    y2, s2 = model.run(x[37:], s1)
    assert np.array_equal(np.concatenate((y1, y2)), y) and np.array_equal(s2, final)
    k = model.kernel()
    assert isinstance(k, Kernel)
    state = k.initial_state.copy()
    direct = [k.step(float(v), k.params, state) for v in x]
    assert np.array_equal(np.array(direct), y)
    again = type(model).from_dict(json.loads(json.dumps(model.to_dict())))
    assert again == model and np.array_equal(again(x), y)


def test_from_dict_refuses_another_models_fields_and_unknown_keys():
    d = _all_models()[0].to_dict()
    with pytest.raises(DataFileError, match="unknown field 'dead_zone_thresholds' of KPModel"):
        KPModel.from_dict(d)
    with pytest.raises(DataFileError, match="unknown field 'bogus' of ModifiedPIModel"):
        ModifiedPIModel.from_dict({**d, "bogus": 1})
    assert ModifiedPIModel.from_dict({**d, "model_type": "x", "provenance": {}}) == \
        _all_models()[0]


@pytest.mark.parametrize("kind", ["kp", "preisach"])
def test_hysteron_outputs_decompose_the_model_from_any_state(kind):
    a, b, h = hysteron_grid((0.0, 1.0), 7)
    w = np.linspace(0.2, 1.0, a.size)
    m = (KPModel(a, b, w, h, (0.0, 1.0), linear=0.3, offset=0.1) if kind == "kp" else
         PreisachModel(a, b, w, (0.0, 1.0), linear=0.3, offset=0.1))
    rng = np.random.default_rng(5)
    u = np.clip(0.5 + rng.normal(size=300).cumsum() * 0.05, 0.0, 1.0)
    _, reached = m.run(u[:100])
    arbitrary = (rng.uniform(-0.5, 1.5, m.n_state) if kind == "kp" else
                 rng.integers(0, 2, m.n_state).astype(float))
    for state in (None, reached, arbitrary):
        H = m.hysteron_outputs(u[100:], state)
        np.testing.assert_allclose(0.3 * u[100:] + H @ w + 0.1, m(u[100:], state), atol=1e-13)
