"""``select_family`` with the record's sample time (``identify --model auto --timed``): the
timed families take part, blocks keep their holds, a record at several rates is scored per
rate segment after a fit that did not see that rate; without a sample time nothing changes.
Ground truth: plants of other classes than every candidate (a PI whose thresholds follow a
low-passed rate to the power 0.7; a dense PI followed by logarithmic creep)."""

from __future__ import annotations

import numpy as np
import pytest

from hystcomp.cli.main import main
from hystcomp.errors import ValidationError
from hystcomp.identification.cross_validation import (rate_segments, select_family,
                                                      timed_families)
from hystcomp.model_io import load_model, read_provenance
from hystcomp.models import PIModel

from ._cli import error_line
from .test_rate_pi_lp import SIGMA, TS, _filtered_plant, _sines


def test_timed_families_are_the_registry_tagged_ones():
    assert timed_families() == ["pi-creep", "rate-pi", "rate-pi-lp", "hammerstein",
                                "hammerstein-static", "hammerstein-lag"]


def test_rate_segments_by_hand():
    # 2 Hz then 10 Hz at 1 kHz: half-periods of 250 and 50 samples; the 10 Hz segment starts
    # at its first turning point that ends a 2 Hz half-period (the 2 Hz minimum at 1.75 s is
    # followed by a 10 Hz rise to the maximum at 2.025 s, 275 samples: still within 2x of 250)
    t = np.arange(4000) * 1e-3
    u = np.where(t < 2, np.sin(2 * np.pi * 2 * t), np.sin(2 * np.pi * 10 * t))
    assert rate_segments(u, 0, 4000, 0.2) == [(0, 2025, 250.0), (2025, 4000, 50.0)]
    # within a window; one rate is one segment; rates less than 2x apart are one rate
    assert rate_segments(u, 2100, 4000, 0.2) == [(2100, 4000, 50.0)]
    one = np.sin(2 * np.pi * 5 * np.arange(3000) * 1e-3)
    assert rate_segments(one, 0, 3000, 0.2) == [(0, 3000, 100.0)]
    close = _sines([5.0, 8.0], cycles=6)
    assert len(rate_segments(close, 0, close.size, 0.2)) == 1
    # too few half-periods at the second rate (fewer than 4) join the first segment
    few = np.r_[_sines([2.0], cycles=4), _sines([20.0], cycles=1)]
    assert len(rate_segments(few, 0, few.size, 0.2)) == 1
    more = np.r_[_sines([2.0], cycles=4), _sines([20.0], cycles=3)]
    assert len(rate_segments(more, 0, more.size, 0.2)) == 2


def test_a_step_and_hold_record_has_one_rate(tmp_path, capsys):
    """excite's step-and-hold record of seed 0 (20 levels held 0.2 s) has reversals 200 and
    400 samples apart, numbers of holds, which were taken for two rates; its half-periods move
    in one sample per step, so none has a rate and the record is one segment, ranked on its
    holds."""
    from hystcomp.datasets import load_csv

    path = tmp_path / "steps.csv"
    assert main(["excite", "--signal", "steps", "--sample-time", "1e-3", "--hold", "0.2",
                 "--levels", "20", "--seed", "0", "-o", str(path)]) == 0
    capsys.readouterr()
    data = load_csv(path)
    reversal = 0.2 * np.ptp(data.u)
    assert rate_segments(data.u, 0, data.u.size, reversal) == [(0, 4000, np.inf)]
    sel = select_family(data.u, data.y, candidates=("pi", "pi-creep"), sample_time=1e-3)
    assert sel.settings["rates"] is None
    assert sel.blocks[0][0] == 0 and sel.blocks[-1][1] == data.u.size   # holds scored too
    # the generator's other seeds and level counts: one segment each
    from hystcomp.experiments import step_hold_excitation
    for seed in range(4):
        for levels in (12, 40):
            u = step_hold_excitation((0.0, 1.0), 1e-2, hold=1.0, levels=levels, seed=seed).values
            assert len(rate_segments(u, 0, u.size, 0.2)) == 1, (seed, levels)


def test_a_multirate_record_still_splits_and_holds_after_it_do_not_count():
    from hystcomp.experiments import multirate_excitation, step_hold_excitation

    u = multirate_excitation((0.0, 1.0), 1e-3, frequencies=(0.5, 2.0, 8.0), periods=6,
                             full_periods=2, floor=0.1).values
    # 6 periods at each rate: 12000, 3000 and 750 samples, half-periods of 1000, 250 and 62.5
    segs = rate_segments(u, 0, u.size, 0.2)
    assert segs == [(0, 12000, 1000.0), (12000, 15000, 250.0), (15000, 15750, 62.0)]
    # steps and holds after the loops join the last segment, whose rate stays its loops'
    steps = step_hold_excitation((0.0, 1.0), 1e-3, hold=0.2, levels=20, seed=0).values
    both = np.r_[u, steps]
    assert rate_segments(both, 0, both.size, 0.2) == [*segs[:2], (15000, both.size, 62.0)]
    # a step is not a loop even when it is a fast sine's single sample apart: a square wave
    square = np.sign(np.sin(2 * np.pi * np.r_[np.arange(2000) * 2e-3, np.arange(2000) * 1e-2]
                            + 0.1))
    assert rate_segments(square, 0, square.size, 0.2)[0][2] == np.inf


@pytest.fixture(scope="module")
def rates_record():
    u = _sines([1.0, 5.0, 20.0, 10.0])
    y = _filtered_plant(u) + SIGMA * np.random.default_rng(8).standard_normal(u.size)
    return u, y


def test_several_rates_are_scored_after_fits_that_did_not_see_them(rates_record):
    # measured (inverse NRMSE %, medians over the 4 rate segments): rate-pi-lp 1.147, pi-creep
    # 3.666, rate-pi 6.063, mpi 6.608, pi 7.008, kp 7.138, gpi 7.339, hammerstein 7.401
    u, y = rates_record
    sel = select_family(u, y, sample_time=TS)
    segs = sel.settings["rates"]
    assert [round(h) for *_, h in segs] == [500, 100, 25, 50]
    assert sel.settings["stride"] == 1       # 25 samples a half-period at 20 Hz: not strided
    assert sel.blocks == [(a, b) for a, b, _ in segs]
    for row in sel.table:
        for blk in row["blocks"]:
            lo, hi = blk["train"]
            seen = [h for a, b, h in segs if a < hi and b > lo]   # segments the fit saw
            here = next(h for a, b, h in segs if a == blk["start"])
            assert all(max(h, here) / min(h, here) >= 2 for h in seen), (blk, seen)
    scores = {row["name"]: row["inverse_nrmse_percent"] for row in sel.table}
    assert set(scores) == {"pi", "mpi", "gpi", "kp", "preisach", *timed_families()}
    assert sel.best == "rate-pi-lp" and sel.model.rate_time_constant > 0
    assert sel.model.sample_time == TS
    static = min(scores[k] for k in ("pi", "mpi", "gpi", "kp"))
    assert scores["rate-pi-lp"] < 0.3 * static


def test_without_a_sample_time_the_selection_is_the_static_one(rates_record):
    u, y = rates_record
    sel = select_family(u, y)
    assert {row["name"] for row in sel.table} == {"pi", "mpi", "gpi", "kp", "preisach"}
    assert sel.settings["sample_time"] is None and sel.settings["rates"] is None
    assert sel.blocks == [(0, 1012), (1012, 2025), (2025, 3038), (3038, 4050)]
    # the static candidates on a one-rate record without holds: the sample time changes no
    # block and no score
    u1 = _sines([5.0], cycles=12)
    y1 = _filtered_plant(u1) + SIGMA * np.random.default_rng(1).standard_normal(u1.size)
    a = select_family(u1, y1, candidates=("pi", "kp"))
    b = select_family(u1, y1, candidates=("pi", "kp"), sample_time=TS)
    assert a.blocks == b.blocks and b.settings["rates"] is None
    assert [(r["name"], r["inverse_nrmse_percent"]) for r in a.table] == \
        [(r["name"], r["inverse_nrmse_percent"]) for r in b.table]


def _creep_record():
    """A PI of 200 plays then log(t) creep (2 % per decade; the docs' pi-creep plant), a
    decaying loop then holds of 2 s to 10 min at 10 Hz."""
    from scipy.signal import fftconvolve

    ts = 0.1
    r = np.linspace(0.0, 1.2, 200)
    static = PIModel(0.5, r, 1.8 * np.exp(-4.0 * r) / 200)
    rng = np.random.default_rng(3)
    t = np.arange(1000) * ts
    holds = np.r_[rng.integers(20, 200, 30), 6000, 3000, 6000]
    u = np.r_[np.exp(-t / 60) * np.sin(2 * np.pi * 0.1 * t),
              np.repeat(rng.uniform(-1, 1, 33), holds)]
    x = static(u)
    creep = 0.02 * np.log10(1.0 + np.arange(u.size) * ts / 0.5)
    y = x + fftconvolve(np.diff(x, prepend=0.0), creep)[:u.size]
    return ts, u, y + 2e-3 * rng.standard_normal(u.size)


def test_holds_are_scored_and_creep_is_found_on_a_creeping_plant():
    # without the sample time two of the four blocks are holds, left out, and pi is picked
    # (measured 1.494 %); with it every sample is in a scored block (two, each moving block
    # with the hold after it) and pi-creep ranks first (measured 0.943 % against pi's
    # 1.389 %; on the block of the long holds 0.365 % against 1.179 %)
    ts, u, y = _creep_record()
    static = select_family(u, y, candidates=("pi", "mpi", "kp"))
    assert static.best == "pi" and len(static.settings["uninformative"]) == 2
    sel = select_family(u, y, candidates=("pi", "mpi", "kp", "pi-creep"), sample_time=ts)
    assert sel.settings["uninformative"] == []
    # the holds after the loop have no rate: one segment (they were taken for a second rate)
    assert sel.settings["rates"] is None and sel.settings["stride"] == 1
    assert sel.blocks[0][0] == 0 and sel.blocks[-1][1] == u.size
    assert sel.best == "pi-creep"
    scores = {row["name"]: row["inverse_nrmse_percent"] for row in sel.table}
    assert scores["pi-creep"] < 0.75 * scores["pi"]
    on_holds = {row["name"]: row["blocks"][-1]["inverse"] for row in sel.table}
    assert on_holds["pi-creep"] < 0.4 * on_holds["pi"]


def _finer(x: np.ndarray, factor: int) -> np.ndarray:
    """``x`` linearly interpolated at ``factor`` samples per sample."""
    return np.interp(np.arange(factor * x.size) / factor, np.arange(x.size), x)


def test_an_over_sampled_record_is_ranked_on_every_stride_th_sample():
    """Loops at 2 and 20 Hz of the rates plant interpolated to 8 samples a sample
    (half-periods of 2000 and 200 samples) are ranked at stride 2 (100 samples in the 20 Hz
    half-period): the table is bitwise that of the record at 4 samples a sample, which is
    its every second sample, with the blocks in samples of the finer record; the winner is
    refitted on the finer one, at its sample time."""
    u = _sines([2.0, 20.0])
    y = _filtered_plant(u) + SIGMA * np.random.default_rng(5).standard_normal(u.size)
    names = ("pi", "rate-pi-lp")
    fine = select_family(_finer(u, 8), _finer(y, 8), candidates=names, sample_time=TS / 8)
    half = select_family(_finer(u, 4), _finer(y, 4), candidates=names, sample_time=TS / 4)
    assert fine.settings["stride"] == 2 and half.settings["stride"] == 1
    # the 20 Hz segment starts at its first maximum, 12.5 ms after 1.5 s (the half-period
    # before it, from the 2 Hz minimum at 1.375 s, is within 2x of 2 Hz's)
    assert fine.blocks == [(2 * a, 2 * b) for a, b in half.blocks] == [(0, 12096),
                                                                       (12096, 13200)]
    assert fine.settings["rates"] == [[2 * a, 2 * b, 2 * h] for a, b, h in
                                      half.settings["rates"]]
    for f, h in zip(fine.table, half.table):
        assert f["name"] == h["name"]
        assert f["inverse_nrmse_percent"] == h["inverse_nrmse_percent"]
        assert f["forward_nrmse_percent"] == h["forward_nrmse_percent"]
        assert [b["train"] for b in f["blocks"]] == [[2 * k for k in b["train"]]
                                                     for b in h["blocks"]]
    assert fine.best == half.best
    assert fine.model.sample_time == TS / 8 and fine.model != half.model


def test_a_hold_is_scored_with_the_block_before_it():
    # one rate, a loop then a long hold: the hold's blocks join the last block where the input
    # moves (no rate segments: the hold has no reversals)
    u = np.r_[_sines([5.0], cycles=8), np.full(1600, 0.3)]
    y = _filtered_plant(u) + SIGMA * np.random.default_rng(4).standard_normal(u.size)
    sel = select_family(u, y, candidates=("pi",), sample_time=TS)
    assert sel.settings["rates"] is None
    assert sel.blocks == [(0, 800), (800, 3200)] and sel.settings["uninformative"] == []
    # the block before the hold is fitted on the loop before it, not on the flat hold
    assert sel.table[0]["blocks"][1]["train"] == [0, 800]
    assert all(np.isfinite(blk["inverse"]) for blk in sel.table[0]["blocks"])


def test_refusals_name_the_parameter():
    u = _sines([5.0], cycles=8)
    y = _filtered_plant(u)
    with pytest.raises(ValidationError, match=r"sample_time of select_family must be > 0; "
                       r"got 0.0"):
        select_family(u, y, sample_time=0.0)
    with pytest.raises(ValidationError, match=r"candidates of select_family must be among "
                       r"\['gpi', 'kp', 'mpi', 'pi', 'preisach'\]; got 'rate-pi'"):
        select_family(u, y, candidates=("pi", "rate-pi"))


def test_identify_auto_timed_on_the_command_line(rates_record, tmp_path, capsys):
    u, y = rates_record
    t = np.arange(u.size) * TS
    csv = tmp_path / "rates.csv"
    csv.write_text("t [s],u [V],y [um]\n" + "".join(
        f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), u.tolist(), y.tolist())))
    out = tmp_path / "auto.json"
    assert main(["identify", str(csv), "--family", "auto", "--timed", "--no-plot",
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "rate-pi-lp" in text and "<- best" in text
    settings = read_provenance(out)["fit_settings"]
    assert settings["selected"] == "rate-pi-lp" and settings["sample_time"] == TS
    assert load_model(out).rate_time_constant > 0
    assert main(["identify", str(csv), "--model", "pi", "--timed", "--no-plot",
                 "-o", str(tmp_path / "pi.json")]) == 2
    line = error_line(capsys)
    assert "--timed" in line and "applies to --family auto only, not 'pi'" in line


def test_a_timed_family_without_an_inverse_is_not_a_candidate():
    # the hysteretic oscillator is timed but has no inverse: it would have no inverse score
    from hystcomp.model_registry import family
    osc = family("hysteretic-oscillator")
    assert "timed" in osc.tags and osc.inverse == "none"
    assert "hysteretic-oscillator" not in timed_families()
