"""The ``rates`` section of `hystcomp reproduce` (issue 23): its figures in results.json,
recomputed from its runs; its plant, records and windows; its words on constructed cases;
its config refusals."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from hystcomp.errors import ConfigError
from hystcomp.model_registry import family
from hystcomp.reproduce import load_config, rates, results_dict

FREQUENCIES = (1.0, 5.0, 20.0, 50.0)
KEYS = [f"{f:g} Hz" for f in FREQUENCIES]


@pytest.fixture(scope="module")
def study(quick_reproduction):
    return quick_reproduction


@pytest.fixture(scope="module")
def section(study):
    return study.sections[rates.NAME]


def test_results_hold_every_figure_recomputed_from_its_run(study, section):
    """results.json's rates entry: error rates by method, loop and "N Hz", each 100 max|e| /
    reference range over the last period (recomputed here from the run's signals), the
    hybrid's ratios to its own 1 Hz figure and the check at 20 and 50 Hz computed from them."""
    res = json.loads(json.dumps(results_dict(study)))["rates"]
    ts = study.config["plant"]["sample_time"]
    assert set(res["error_rate_percent"]) == {"paper", "static", "rate_aware"}
    for method, loops in res["error_rate_percent"].items():
        assert set(loops) == {"open_loop", "hybrid"}
        for loop, by_rate in loops.items():
            assert list(by_rate) == KEYS
            for f, key in zip(FREQUENCIES, KEYS):
                run = section.simulations[(method, loop, f)]
                n = int(round(2 / f / ts))  # 2 periods, the last one scored
                assert run.reference.size == n and run.start == n - int(round(1 / f / ts))
                window = slice(run.start, None)
                e, r = run.reference[window] - run.y[window], run.reference[window]
                assert by_rate[key] == pytest.approx(100 * np.abs(e).max() / np.ptp(r),
                                                     rel=1e-12)
        ratios = res["hybrid_over_first_rate"][method]
        assert list(ratios) == KEYS[1:]
        for key in KEYS[1:]:
            assert ratios[key] == pytest.approx(loops["hybrid"][key] / loops["hybrid"]["1 Hz"])
        holds = all(ratios[k] <= 2.0 for k in ("20 Hz", "50 Hz"))
        assert res["check"]["holds"][method] is holds
    assert res["check"]["frequencies"] == [20.0, 50.0] and res["check"]["factor"] == 2.0
    assert res["models"]["paper"] == "inverse-pi"
    assert res["error_rate_unit"].startswith("% of the reference range")


def test_the_section_runs_on_the_rate_dependent_plant_and_its_own_records(study, section):
    """The tracked plant is the study's MSMA with rate_weight (the reference through the open
    loop differs from the rate-independent plant's output on the same command), the models
    come from records at other rates than the tracked ones, and the chosen families are the
    lowest validation NRMSE of their group (a refused fit last)."""
    from hystcomp.problems.msma import make_plant

    cfg = study.config
    s = section.settings
    assert s["rate_weight"] == 2.5e-4
    run = section.simulations[("paper", "open_loop", 50.0)]
    on = make_plant(cfg, study.seeds["plant_noise"], rate_weight=s["rate_weight"])
    off = make_plant(cfg, study.seeds["plant_noise"])
    assert np.array_equal(on.simulate(run.u), run.y)
    assert not np.allclose(off.simulate(run.u), run.y, atol=1e-3)
    seen = set(s["identification_frequencies"]) | set(s["validation_frequencies"])
    assert not seen & set(s["frequencies"])
    for group, chosen in (("static", section.chosen["static"]),
                          ("rate_aware", section.chosen["rate_aware"])):
        table = section.selection[group]
        scores = [row["validation_nrmse_percent"] for row in table]
        assert scores == sorted(scores) and table[0]["name"] == chosen
    assert section.record_samples["slow_segment"] == int(round(3 / 2.0 / 1e-4))


def test_hybrid_gains_follow_the_rule_and_every_hybrid_runs_its_own(study, section):
    """``[rates] hybrid_gains``: ``hand_tuned`` the [pid] gains, ``proportional`` their Kp
    alone, ``designed`` (the default) the grid of scaled hand-tuned gains, smallest first;
    each method's hybrid runs the gains results.json states for it: with Ki = 0 its command
    is the feedforward's plus Kp times the error, sample for sample."""
    from hystcomp.problems.msma import make_plant

    cfg = study.config
    kp, ki, kd = cfg["pid"]["hand_tuned"]
    assert cfg["rates"]["hybrid_gains"] == "designed" and ki > 0
    rule = {r: {**cfg, "rates": {**cfg["rates"], "hybrid_gains": r}}
            for r in rates.GAIN_RULES}
    assert rates.hybrid_gains(rule["hand_tuned"]) == [[kp, ki, kd]]
    assert rates.hybrid_gains(rule["proportional"]) == [[kp, 0.0, 0.0]]
    grid = rates.hybrid_gains(rule["designed"])
    assert len(grid) == 8 and grid[0] == [0.0, 0.0, kd] and grid[3] == [3 * kp, 0.0, kd]
    assert grid[-1] == [3 * kp, ki, kd]
    gains = json.loads(json.dumps(results_dict(study)))["rates"]["hybrid_gains"]
    assert set(gains) == set(rates.METHODS) and all(g in grid for g in gains.values())
    lo, hi = make_plant(cfg, 0).input_range
    checked = 0
    for (method, loop, f), hybrid in section.simulations.items():
        if loop != "hybrid" or gains[method][1] != 0.0:
            continue
        # the open loop's command is the feedforward's on the same reference; the hybrid
        # adds Kp (r(k) - y(k-1)), y(-1) = r(0), and saturates
        ff = section.simulations[(method, "open_loop", f)].u
        measured = np.r_[hybrid.reference[0], hybrid.y[:-1]]
        np.testing.assert_allclose(hybrid.u, np.clip(ff + gains[method][0] * (
            hybrid.reference - measured), lo, hi), rtol=0, atol=1e-12)
        checked += 1
    assert checked >= 4


def test_designed_gains_by_construction(study):
    """On a stand-in whose feedforward is exact and noise-free every candidate tracks
    alike and the first (no feedback) is kept; with a feedforward of half the plant's gain
    the largest proportional gain removes most of the error, and it is chosen."""
    from hystcomp.control import InverseFeedforward
    from hystcomp.control.replay import Replay
    from hystcomp.models import PIModel
    from hystcomp.plants import PIPlant
    from hystcomp.signals import Signal

    cfg = study.config
    ts = cfg["plant"]["sample_time"]
    t = np.arange(2000) * ts
    ref = Signal(t, 0.5 - 0.4 * np.cos(2 * np.pi * 5.0 * t))
    plant_model = PIModel(1.0, [0.05, 0.1], [0.5, 0.3])

    def stand_in():
        return PIPlant(plant_model, (-10.0, 10.0), sample_time=ts)

    grid = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.3, 0.0, 0.0]]   # loop gains below 1
    exact = [(Replay(InverseFeedforward.from_model(plant_model), ref.values), ref, 1000)]
    assert rates.design_gains(cfg, stand_in, exact, grid, (-10.0, 10.0)) == grid[0]
    half = PIModel(2.0, [0.05, 0.1], [1.0, 0.6])       # twice the slopes: half the command
    off = [(Replay(InverseFeedforward.from_model(half), ref.values), ref, 1000)]
    assert rates.design_gains(cfg, stand_in, off, grid, (-10.0, 10.0)) == grid[2]
    assert rates.design_gains(cfg, stand_in, off, grid[:1], (-10.0, 10.0)) == grid[0]


def test_report_and_summary_print_the_table_and_the_check(study, section):
    from hystcomp.reproduce.outputs import report_markdown

    report = report_markdown(study, results_dict(study), [])
    assert "## Rates: tracking error against the reference's rate" in report
    assert "| method | loop | 1 Hz | 5 Hz | 20 Hz | 50 Hz |" in report
    cell = f"{section.rate('paper', 'hybrid', 50.0):.2f} %"
    assert cell in report
    lines = section.summary()
    assert len(lines) == 7 and all("% of the reference range" in line for line in lines[:6])
    assert lines[-1].startswith("rates check: hybrid at 20 and 50 Hz <= 2 x its own 1 Hz")


def _section(hybrid: dict[str, tuple[float, ...]]) -> rates.RatesSection:
    """A section whose hybrid error rates at 1, 5, 20, 50 Hz are given (open loop 10 %)."""
    sims = {}
    for m in rates.METHODS:
        for lp in rates.LOOPS:
            figures = hybrid[m] if lp == "hybrid" else (10.0,) * 4
            for f, v in zip(FREQUENCIES, figures):
                sims[(m, lp, f)] = SimpleNamespace(metrics={"error_rate_percent": v})
    s = {"frequencies": list(FREQUENCIES), "check_frequencies": [20.0, 50.0],
         "check_factor": 2.0}
    return rates.RatesSection(s, {}, {}, {"paper": "inverse-pi", "static": "kp",
                                          "rate_aware": "rate-pi"}, sims, 0.0)


def test_check_note_follows_the_figures():
    """Holds at exactly 2x and below, fails above on either checked rate; the ratios and the
    1 Hz figure are printed; the lowest hybrid at each checked rate is named from them."""
    sec = _section({"paper": (1.0, 1.5, 2.0, 2.0), "static": (1.0, 1.0, 1.9, 2.1),
                    "rate_aware": (4.0, 4.0, 9.0, 3.0)})
    text = rates.check_note(sec)
    assert "paper method holds (2, 2 times its 1.00 %)" in text
    assert "best static fails (1.9, 2.1 times its 1.00 %)" in text
    assert "best rate-aware fails (2.25, 0.75 times its 4.00 %)" in text
    assert "20 Hz best static (1.90 %), 50 Hz paper method (2.00 %)" in text
    assert sec.holds("paper") and not sec.holds("static") and not sec.holds("rate_aware")
    sec = _section({"paper": (1.0, 1.0, 2.5, 2.0), "static": (1.0, 1.0, 1.0, 1.0),
                    "rate_aware": (4.0, 4.0, 8.0, 0.5)})
    text = rates.check_note(sec)
    assert "paper method fails" in text and "best static holds" in text
    assert "best rate-aware holds (2, 0.125 times its 4.00 %)" in text
    assert "20 Hz best static (1.00 %), 50 Hz best rate-aware (0.50 %)" in text


@pytest.mark.parametrize("text, message", [
    ("[rates]\nstatic_candidates = 'kp rate-pi'\n",
     r"config key rates.static_candidates must be a space-separated list of distinct families "
     r"out of pi, mpi, gpi, kp, pi-poly; got 'kp rate-pi'"),
    ("[rates]\nrate_candidates = 'kp'\n",
     r"rates.rate_candidates must be a space-separated list of distinct families out of "
     r"pi-creep, rate-pi, rate-pi-lp, hammerstein, hammerstein-static, hammerstein-lag; "
     r"got 'kp'"),
    ("[rates.quick]\nrate_candidates = 'rate-pi rate-pi'\n",
     r"rates.quick.rate_candidates must be"),
    ("[rates]\nfrequencies = [1.0, 2501.0]\n", r"rates.frequencies must be a non-empty list "
     r"of rates of at least 4 samples a period at plant.sample_time = 0.0001 s \(<= 2500 Hz\)"),
    ("[rates]\nfrequencies = [1.0, 2500.0]\ncheck_frequencies = [2500.0]\n", None),
    ("[rates]\nidentification_frequencies = [501.0]\n",
     r"rates.identification_frequencies must be .* at least 20 samples a period"),
    ("[rates]\nfrequencies = []\n", r"rates.frequencies must be a non-empty list"),
    ("[rates]\ncheck_frequencies = [1.0]\n", r"rates.check_frequencies must be rates of "
     r"rates.frequencies after the first \(\[5.0, 20.0, 50.0\]\)"),
    ("[rates]\nrate_weight = -1e-4\n", r"rates.rate_weight must be a number >= 0 <= 1"),
    ("[rates]\nperiods = 1\n", r"rates.periods must be an integer >= 2"),
    ("[rates]\ncheck_factor = 0.5\n", r"rates.check_factor must be a number >= 1"),
    ("[rates.quick]\nrate_weight = 1e-4\n", r"unknown config key rates.quick.rate_weight"),
    ("[rates]\nhybrid_gains = 'tuned'\n", r"config key rates.hybrid_gains must be one of "
     r"designed, proportional, hand_tuned; got 'tuned'"),
])
def test_bad_rates_config_is_refused_naming_the_key(tmp_path, text, message):
    path = tmp_path / "c.toml"
    path.write_text(text)
    if message is None:  # the limit itself is accepted
        assert load_config(path)["rates"]["frequencies"][-1] == 2500.0
        return
    with pytest.raises(ConfigError, match=message):
        load_config(path)


def test_a_rate_candidate_that_takes_a_static_model_is_fitted_over_the_given_one():
    """``hammerstein-static`` among the rate candidates keeps the static model it is given
    (the section passes its best static one) and fits only its dynamics; ``hammerstein-lag``
    refits that model's family at its quick size on the given rows of each lagged input; the
    others ignore it."""
    from scipy.signal import lfilter

    from hystcomp.datasets import Dataset
    from hystcomp.models import HammersteinModel, PIModel

    ts = 1e-3
    t = np.arange(4000) * ts
    u = 0.4 * (1 - np.cos(2 * np.pi * np.where(t < 2, 1.0, 15.0) * t))   # from rest at 0
    plant = HammersteinModel(1.0, [0.1, 0.2], [0.3, 0.2], [-0.9], [0.1], ts, 0.1)
    data = Dataset(t, u, plant(u))
    static = PIModel(1.0, [0.1, 0.2], [0.3, 0.2], 0.1)        # the plant's static part
    given = ("pi", static, slice(0, 2000, 2))
    name, model, table = rates._best(["rate-pi", "hammerstein-static"], data, data, ts, given)
    assert {row["name"] for row in table} == {"rate-pi", "hammerstein-static"}
    assert name == "hammerstein-static" and table[0]["validation_nrmse_percent"] < 1e-6
    over = rates._best(["hammerstein-static"], data, data, ts, given)[1]
    lag = rates._best(["hammerstein-lag"], data, data, ts, given)[1]
    # S: the given model's family at its quick size, refitted to the given rows of the input
    # behind the lag found (0.53 ms: the 1 Hz rows show some of G's loop)
    lam = np.exp(-ts / lag.input_time_constant)
    lagged = lfilter([1 - lam], [1, -lam], u)
    refit = family("pi").fit_model(lagged[:2000:2], plant(u)[:2000:2],
                                   n_operators=family("pi").quick_size).model
    assert 0 < lag.input_time_constant < 1e-3 and lag.static == refit
    assert over.static is static and over.sample_time == ts
    # the plant's lag exactly (its second pole at 0: the plant has one)
    np.testing.assert_allclose(np.sort(np.abs(over.poles)), [0.0, 0.9], atol=1e-6)
