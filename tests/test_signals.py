"""Tests of the reference and interference signals (issue 4)."""

from __future__ import annotations

import numpy as np
import pytest

from hystcomp.errors import ValidationError
from hystcomp.signals import (Disturbance, band_limited_noise, decaying_sinusoid, multisine,
                              one_sided_sinusoid, random_interference, sinusoid, staircase,
                              step_disturbance, time_axis, triangle)

TS = 1e-3


def test_time_axis_and_validation():
    assert time_axis(0.1, 0.5).tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ValidationError, match="sample_time of sinusoid must be > 0"):
        sinusoid(1.0, 1.0, -1e-3, 1.0)
    with pytest.raises(ValidationError, match="amplitude of triangle must be >= 0"):
        triangle(-1.0, 1.0, TS, 1.0)
    with pytest.raises(ValidationError, match="duration of sinusoid must be finite"):
        sinusoid(1.0, 1.0, TS, np.nan)


def test_sinusoids():
    t, r = sinusoid(2.0, 5.0, TS, 1.0, offset=1.0)
    np.testing.assert_allclose(r, 1.0 + 2.0 * np.sin(2 * np.pi * 5 * t))
    t, r = one_sided_sinusoid(0.5, 1.0, TS, 2.0)
    assert r[0] == 0.0 and r.min() >= 0.0 and r.max() == pytest.approx(1.0)
    assert r[500] == pytest.approx(1.0)  # maximum at half a period


def test_decaying_sinusoid_nests_its_loops():
    t, r = decaying_sinusoid(0.3, 2.0, TS, 3.0)
    assert r[0] == 0.0
    period = 500
    peaks = [r[k * period + 250] for k in range(6)]
    troughs = [r[k * period] for k in range(6)]
    assert np.all(np.diff(peaks) < 0) and np.all(np.diff(troughs) > 0)


def test_triangle_by_hand():
    t, r = triangle(1.0, 2.0, TS, 1.0)
    assert r[0] == 0.0 and r[250] == pytest.approx(2.0) and r[500] == pytest.approx(0.0)
    np.testing.assert_allclose(np.diff(r[:250]), 4 * 1.0 * 2.0 * TS, atol=1e-12)


def test_multisine_is_sum_of_sinusoids():
    t, r = multisine([1.0, 0.5], [1.0, 3.0], TS, 1.0, offset=0.2, phases=[0.0, 1.0])
    ref = 0.2 + sinusoid(1.0, 1.0, TS, 1.0).values + sinusoid(0.5, 3.0, TS, 1.0, phase=1.0).values
    np.testing.assert_allclose(r, ref, atol=1e-12)
    with pytest.raises(ValidationError, match="frequencies > 0"):
        multisine([1.0], [-1.0], TS, 1.0)


def test_staircase_levels():
    t, r = staircase([0.1, 0.4, 0.2], 0.1, TS, 0.5)
    assert r[0] == 0.1 and r[99] == 0.1 and r[100] == 0.4 and r[250] == 0.2 and r[300] == 0.1


def test_random_interference_bounded_seeded_and_correlated():
    d = random_interference(0.02, 1e-4, 1.0, hold_time=0.01, seed=11)
    assert d.entry == "output" and len(d) == 10000
    assert np.abs(d.values).max() <= 0.02 and np.abs(d.values).max() > 0.015
    same = random_interference(0.02, 1e-4, 1.0, hold_time=0.01, seed=11)
    other = random_interference(0.02, 1e-4, 1.0, hold_time=0.01, seed=12)
    assert np.array_equal(d.values, same.values) and not np.array_equal(d.values, other.values)
    x = d.values - d.values.mean()
    assert np.dot(x[1:], x[:-1]) / np.dot(x, x) > 0.95   # correlated over the hold time
    assert random_interference(0.02, 1e-4, 0.1, seed=1, entry="input").entry == "input"


def test_band_limited_noise_rms_and_band():
    d = band_limited_noise(0.01, 20.0, TS, 4.0, seed=3)
    assert np.sqrt(np.mean(d.values ** 2)) == pytest.approx(0.01, rel=1e-12)
    spec = np.abs(np.fft.rfft(d.values)) ** 2
    f = np.fft.rfftfreq(d.values.size, TS)
    assert spec[f > 100].sum() < 1e-3 * spec.sum()
    assert np.array_equal(d.values, band_limited_noise(0.01, 20.0, TS, 4.0, seed=3).values)
    with pytest.raises(ValidationError, match="cutoff of band_limited_noise must be < 500"):
        band_limited_noise(0.01, 600.0, TS, 1.0)


def test_step_disturbance_and_entry_validation():
    d = step_disturbance(0.01, 0.25, TS, 0.5, entry="input")
    assert d.values[249] == 0.0 and d.values[250] == 0.01 and d.entry == "input"
    with pytest.raises(ValidationError, match="entry of Disturbance must be 'output' or 'input'"):
        Disturbance(d.t, d.values, entry="both")
