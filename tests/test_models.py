"""PI models: hand-computed values, analytical inverse identities, form conversions, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hystcomp import (InversionError, PIModel, PlayOperatorBank, ShapeError, StopPIModel,
                      StopOperatorBank, ValidationError)

from .strategies import admissible_pi_models, signals


def _close(a, b, scale, rel=1e-9):
    np.testing.assert_allclose(a, b, rtol=0, atol=rel * scale)


def test_pi_output_by_hand():
    # y = x + 0.5 F_0[x] + 0.5 F_0.5[x]; F_0.5 = 0, 0.5, 0.5 on x = 0, 1, 0
    y, z = PIModel(1.0, [0.0, 0.5], [0.5, 0.5]).run([0.0, 1.0, 0.0])
    assert y.tolist() == [0.0, 1.75, 0.25]
    assert z.tolist() == [0.0, 0.5]


def test_inverse_parameters_by_hand():
    # p0 = 1, r = 0.5, p = 1: P0 = 1, P1 = 2, so p0' = 1, p1' = -1/(2*1), r1' = 1*0.5.
    inv = PIModel(1.0, [0.5], [1.0], offset=0.2).inverse()
    assert inv.p0 == 1.0
    assert inv.weights.tolist() == [-0.5]
    assert inv.thresholds.tolist() == [0.5]
    assert inv.offset == pytest.approx(-0.1)  # -c / P_n
    # loading to y = 3 + 0.2 needs x = 1.75: 1.75 + (1.75 - 0.5) + 0.2 = 3.2
    x, _ = inv.run([3.2], PIModel(1.0, [0.5], [1.0], offset=0.2).inverse_state())
    assert x[0] == pytest.approx(1.75)


def test_inverse_thresholds_against_explicit_sum():
    m = PIModel(0.7, [0.0, 0.1, 0.4, 0.9], [0.3, -0.2, 0.5, 0.1])
    r, p = m.thresholds, m.weights
    expected = [m.p0 * r[i] + sum(p[j] * (r[i] - r[j]) for j in range(i)) for i in range(4)]
    np.testing.assert_allclose(m.inverse().thresholds, expected, rtol=1e-15)
    assert np.all(np.diff(m.inverse().thresholds) > 0)


@given(model=admissible_pi_models(), x=signals())
def test_inverse_of_model_is_identity(model, x):
    y, _ = model.run(x)
    xi, _ = model.inverse().run(y, model.inverse_state())
    _close(xi, x, 1 + np.ptp(x))


@given(model=admissible_pi_models(), y=signals())
def test_model_of_inverse_is_identity(model, y):
    inv = model.inverse()
    x, _ = inv.run(y)
    y2, _ = model.run(x, inv.inverse_state())
    _close(y2, y, 1 + np.ptp(y))


@given(model=admissible_pi_models(), pre=signals(), x=signals())
def test_inverse_from_a_reached_state(model, pre, x):
    _, z = model.run(pre)
    y, _ = model.run(x, z)
    xi, _ = model.inverse().run(y, model.inverse_state(z))
    _close(xi, x, 1 + np.ptp(x) + np.ptp(pre))


@given(model=admissible_pi_models(), pre=signals(), x=signals())
def test_stop_form_is_the_same_model(model, pre, x):
    stop = model.to_stop()
    _, z = model.run(pre)
    _, s = stop.run(pre)
    y_play, _ = model.run(x, z)
    y_stop, _ = stop.run(x, s)
    scale = 1 + np.abs(np.concatenate([pre, x])).max()
    _close(y_stop, y_play, scale, rel=1e-11)
    back = stop.to_play()
    assert back.p0 == pytest.approx(model.p0, rel=1e-12, abs=1e-12)
    np.testing.assert_array_equal(back.weights, model.weights)
    xi, _ = stop.inverse().run(y_stop, stop.inverse_state(s))
    _close(xi, x, scale)


@given(model=admissible_pi_models(), x=signals(min_size=2), seed=st.integers(0, 2**32 - 1))
def test_model_streaming_equals_batch_equals_chunked(model, x, seed):
    cut = np.random.default_rng(seed).integers(1, x.size)
    for m in (model, model.to_stop()):
        full, final = m.run(x)
        a, s = m.run(x[:cut])
        b, _ = m.run(x[cut:], s)
        assert np.array_equal(np.concatenate([a, b]), full)
        state, ys = None, []
        for xk in x:
            yk, state = m.step(xk, state)
            ys.append(yk)
        assert np.array_equal(np.array(ys), full)


@given(model=admissible_pi_models(), x=signals())
def test_model_equals_weighted_operator_bank(model, x):
    """Independent path: the operator bank outputs combined with the weights by numpy."""
    plays, _ = PlayOperatorBank(model.thresholds).run(x)
    expected = model.p0 * x + plays @ model.weights + model.offset
    _close(model(x), expected, 1 + np.abs(expected).max(), rel=1e-12)
    stop = model.to_stop()
    stops, _ = StopOperatorBank(stop.thresholds).run(x)
    expected = stop.linear_weight * x + stops @ stop.weights + stop.offset
    _close(stop(x), expected, 1 + np.abs(expected).max(), rel=1e-12)


@given(model=admissible_pi_models())
def test_initial_loading_curve_matches_a_monotone_run(model):
    top = 1.2 * model.thresholds[-1] + 0.5
    for ramp in (np.linspace(0, top, 400), np.linspace(0, -top, 400)):
        scale = 1 + abs(model.initial_loading_curve([top])[0])
        _close(model.initial_loading_curve(ramp), model(ramp), scale, rel=1e-12)
        stop = model.to_stop()
        _close(stop.initial_loading_curve(ramp), stop(ramp), scale, rel=1e-12)


def test_loading_curve_slopes_are_the_cumulative_slopes():
    m = PIModel(0.5, [0.0, 1.0, 2.0], [0.2, 0.3, -0.4])
    x = np.array([0.5, 0.9, 1.5, 1.9, 2.5, 2.9])
    phi = m.initial_loading_curve(x)
    slopes = np.diff(phi)[::2] / 0.4
    np.testing.assert_allclose(slopes, m.cumulative_slopes[1:], rtol=1e-12)


def test_inversion_errors_name_the_index_and_value():
    with pytest.raises(InversionError, match=r"p0 must be > 0; got p0 = -0.5"):
        PIModel(-0.5, [0.0], [1.0]).inverse()
    with pytest.raises(InversionError, match=r"got P_2 = -0.5 \(weights\[1\] = -1.5\)"):
        PIModel(0.5, [0.0, 1.0, 2.0], [0.5, -1.5, 3.0]).inverse()
    # stop form a = 0, b = 1: play form p0 = a + b = 1, P_1 = a = 0
    with pytest.raises(InversionError, match=r"got P_1 = 0.0"):
        StopPIModel(0.0, [0.5], [1.0]).inverse()
    assert not PIModel(0.5, [0.0, 1.0], [0.5, -1.0]).is_invertible()
    assert PIModel(0.5, [0.0, 1.0], [-0.2, 0.1]).is_invertible()


def test_bad_parameters_are_refused():
    with pytest.raises(ShapeError, match=r"thresholds and weights of PIModel must have the same "
                                         r"length; got thresholds of shape \(2,\) and weights of shape \(3,\)"):
        PIModel(1.0, [0.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValidationError, match=r"weights of StopPIModel must be finite; got weights\[0\] = nan"):
        StopPIModel(1.0, [0.0], [np.nan])
    with pytest.raises(ValidationError, match=r"p0 of PIModel must be finite; got inf"):
        PIModel(np.inf, [0.0], [1.0])
    with pytest.raises(ShapeError, match=r"state of PIModel must have length 1; got length 2"):
        PIModel(1.0, [0.0], [1.0]).run([1.0], [0.0, 0.0])
    with pytest.raises(TypeError, match=r"input_unit of PIModel must be a str"):
        PIModel(1.0, [0.0], [1.0], input_unit=3)


def test_models_compare_by_value():
    a = PIModel(1.0, [0.0, 1.0], [0.5, 0.5], input_unit="T", output_unit="mm")
    assert a == PIModel(1.0, [0.0, 1.0], [0.5, 0.5], input_unit="T", output_unit="mm")
    assert a != PIModel(1.0, [0.0, 1.0], [0.5, 0.6], input_unit="T", output_unit="mm")
    assert a.inverse().input_unit == "mm" and a.inverse().output_unit == "T"
    assert a.weights.flags.writeable is False
