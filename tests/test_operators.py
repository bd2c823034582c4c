"""Play and stop operators: hand-computed values, invariants, streaming == batch == chunked."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hystcomp import (PlayOperator, PlayOperatorBank, ShapeError, StopOperator, StopOperatorBank,
                      StopState, ValidationError)

from .strategies import signals, threshold_grids

# x: rise, small reversal, reversal, constant, small rise, a jump of 10 > 2r both ways.
X = [0.0, 3.0, 2.5, -1.0, -1.0, 0.5, 5.0, -5.0]
PLAY_R1 = [0.0, 2.0, 2.0, 0.0, 0.0, 0.0, 4.0, -4.0]  # by hand from F(k) = max(x-r, min(x+r, F(k-1)))
STOP_R1 = [0.0, 1.0, 0.5, -1.0, -1.0, 0.5, 1.0, -1.0]  # by hand from E(k) = clip(dx + E(k-1), -r, r)


def test_play_hand_computed():
    y, z = PlayOperator(1.0).run(X)
    assert y.tolist() == PLAY_R1
    assert z == -4.0


def test_stop_hand_computed():
    e, (last, e_last) = StopOperator(1.0).run(X)
    assert e.tolist() == STOP_R1
    assert (last, e_last) == (-5.0, -1.0)


def test_play_nonzero_initial_state_and_identity():
    # z0 = 3 with r = 1 and x(0) = 0: F(0) = max(-1, min(1, 3)) = 1.
    assert PlayOperator(1.0).run([0.0, 0.0], state=3.0)[0].tolist() == [1.0, 1.0]
    x = np.array([0.3, -2.0, 7.0])
    assert np.array_equal(PlayOperator(0.0).run(x)[0], x)


def test_stop_nonzero_initial_state():
    # last input 2, e0 = 0.5, r = 1: E(0) = clip(0 - 2 + 0.5) = -1; then +0.25 -> -0.75
    e, s = StopOperator(1.0).run([0.0, 0.25], state=(2.0, 0.5))
    assert e.tolist() == [-1.0, -0.75]
    assert s == (0.25, -0.75)


def test_bank_columns_equal_single_operators():
    r = [0.0, 0.5, 1.0, 2.5]
    out, _ = PlayOperatorBank(r).run(X)
    for i, ri in enumerate(r):
        assert np.array_equal(out[:, i], PlayOperator(ri).run(X)[0])
    out, _ = StopOperatorBank(r).run(X)
    for i, ri in enumerate(r):
        assert np.array_equal(out[:, i], StopOperator(ri).run(X)[0])


def test_state_argument_is_not_modified():
    bank = PlayOperatorBank([0.5, 1.0])
    z0 = np.array([0.2, -0.3])
    bank.run([1.0, 2.0], z0)
    assert z0.tolist() == [0.2, -0.3]
    s0 = StopState(0.1, np.array([0.05, 0.0]))
    StopOperatorBank([0.5, 1.0]).run([1.0], s0)
    assert s0.outputs.tolist() == [0.05, 0.0]


@given(x=signals(), r=threshold_grids())
def test_play_stays_within_threshold_of_input(x, r):
    out, _ = PlayOperatorBank(r).run(x)
    assert np.all(np.abs(x[:, None] - out) <= r + 1e-12)


@given(x=signals(), r=threshold_grids())
def test_stop_is_bounded_and_complements_play(x, r):
    play, zf = PlayOperatorBank(r).run(x)
    stop, sf = StopOperatorBank(r).run(x)
    assert np.all(np.abs(stop) <= r)
    scale = 1.0 + np.max(np.abs(x))
    np.testing.assert_allclose(stop, x[:, None] - play, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(sf.to_play(), zf, rtol=0, atol=1e-12 * scale)


@given(x=signals(min_size=2), r=threshold_grids(), seed=st.integers(0, 2**32 - 1))
def test_rate_independence(x, r, seed):
    """Re-timing the input (repeating samples, inserting monotone intermediate points) leaves the
    output at the original samples unchanged."""
    rng = np.random.default_rng(seed)
    reps = rng.integers(1, 4, size=x.size)
    pieces = []
    prev = x[0]
    for xi, k in zip(x, reps):
        pieces.append(prev + (xi - prev) * np.linspace(0.0, 1.0, k + 1)[1:])  # ends exactly at xi
        prev = xi
    slow = np.concatenate(pieces)
    ends = np.cumsum(reps) - 1
    bank = PlayOperatorBank(r)
    fast_out, _ = bank.run(x)
    slow_out, _ = bank.run(slow)
    np.testing.assert_allclose(slow_out[ends], fast_out, rtol=0, atol=1e-12 * (1 + np.abs(x).max()))


@given(r=threshold_grids(), seed=st.integers(0, 2**32 - 1))
def test_return_point_memory(r, seed):
    """Wiping-out: a minor loop inside [lo, hi] started at hi returns the state to that at hi."""
    rng = np.random.default_rng(seed)
    hi = rng.uniform(0.5, 3.0)
    lo = hi - rng.uniform(0.1, 2 * hi)
    history = np.concatenate([rng.normal(size=20), [lo - 1.0, hi]])
    minor = rng.uniform(lo, hi, size=30)
    bank = PlayOperatorBank(r)
    _, z_at_hi = bank.run(history)
    _, z_back = bank.run(np.concatenate([history, [lo], minor, [hi]]))
    np.testing.assert_array_equal(z_back, z_at_hi)


@given(x=signals(), r=threshold_grids(), seed=st.integers(0, 2**32 - 1))
def test_play_is_lipschitz_in_the_input(x, r, seed):
    x2 = x + np.random.default_rng(seed).normal(scale=0.3, size=x.size)
    a, _ = PlayOperatorBank(r).run(x)
    b, _ = PlayOperatorBank(r).run(x2)
    assert np.all(np.abs(a - b) <= np.max(np.abs(x - x2)) + 1e-12)


@given(x=signals(min_size=2), r=threshold_grids(), seed=st.integers(0, 2**32 - 1))
def test_streaming_equals_batch_equals_chunked(x, r, seed):
    cut = np.random.default_rng(seed).integers(1, x.size)
    for bank in (PlayOperatorBank(r), StopOperatorBank(r)):
        full, final = bank.run(x)
        a, s = bank.run(x[:cut])
        b, s = bank.run(x[cut:], s)
        assert np.array_equal(np.vstack([a, b]), full)
        state = None
        rows = []
        for xk in x:
            out_k, state = bank.step(xk, state)
            rows.append(out_k)
        assert np.array_equal(np.array(rows), full)
        if isinstance(final, StopState):
            assert final.last_input == s.last_input == state.last_input
            assert np.array_equal(final.outputs, state.outputs)
        else:
            assert np.array_equal(final, state)


@pytest.mark.parametrize("thresholds, message", [
    ([0.5, 0.2], r"thresholds of PlayOperatorBank must be strictly increasing; got "
                 r"thresholds\[1\] = 0.2 after thresholds\[0\] = 0.5"),
    ([0.0, 0.0], r"strictly increasing"),
    ([-0.1, 0.2], r"thresholds of PlayOperatorBank must be >= 0; got thresholds\[0\] = -0.1"),
    ([0.1, np.nan], r"must be finite; got thresholds\[1\] = nan"),
    ([], r"must not be empty"),
    ([[0.1, 0.2]], r"must be 1-D"),
])
def test_bad_thresholds_are_refused(thresholds, message):
    with pytest.raises(ValidationError, match=message):
        PlayOperatorBank(thresholds)


def test_bad_signals_and_states_are_refused():
    bank = PlayOperatorBank([0.0, 1.0])
    with pytest.raises(ValidationError, match=r"x of PlayOperatorBank must be finite; got x\[1\] = inf"):
        bank.run([0.0, np.inf])
    with pytest.raises(ShapeError, match=r"x of PlayOperatorBank must be 1-D"):
        bank.run(np.zeros((2, 2)))
    with pytest.raises(ShapeError, match=r"must not be empty"):
        bank.run([])
    with pytest.raises(ShapeError, match=r"state of PlayOperatorBank must have length 2; got length 3"):
        bank.run([0.0], [0.0, 0.0, 0.0])
    with pytest.raises(TypeError, match=r"state of StopOperatorBank must be a StopState"):
        StopOperatorBank([1.0]).run([0.0], [0.0])
    with pytest.raises(ValidationError, match=r"threshold of PlayOperator must be >= 0; got -1"):
        PlayOperator(-1)
    with pytest.raises(ValidationError, match=r"x_k of PlayOperatorBank must be a real number"):
        bank.step("a")
