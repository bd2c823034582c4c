"""`hystcomp reproduce`: config validation, determinism, outputs, atomic output folder."""

from __future__ import annotations

import json

import pytest

from hystcomp.cli import main
from hystcomp.errors import ConfigError
from hystcomp.reproduce import SCENARIOS, load_config, results_dict, run_study


@pytest.mark.parametrize("text, message", [
    ("[tuning]\nn_partcles = 8\n", r"unknown config key tuning.n_partcles"),
    ("[tuning]\nn_particles = 'eight'\n", r"config key tuning.n_particles must be an integer"),
    ("[identification]\nforgetting_factor = 1.5\n",
     r"config key identification.forgetting_factor must be a number > 0 <= 1; got 1.5"),
    ("[pid]\nhand_tuned = [1.0, 2.0]\n", r"config key pid.hand_tuned must be a list of 3 numbers"),
    ("[tuning]\nbounds_low = [3.0, 0.0, 0.0]\n", r"tuning.bounds_low\[0\] must be < "),
    ("seed = -1\n", r"config key seed must be an integer >= 0; got -1"),
    ("[plant\n", r"is not valid TOML"),
])
def test_bad_config_is_refused_naming_the_key(tmp_path, text, message):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_config(path)


def test_cli_refuses_bad_config_before_any_work(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text("[reference]\nsamples = 3\n")
    out = tmp_path / "results"
    assert main(["reproduce", "--config", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "reference.samples" in err and "\n" not in err
    assert not out.exists()


@pytest.fixture(scope="module")
def quick_study():
    return run_study(load_config(quick=True))


def test_quick_study_is_deterministic_and_feedback_helps(quick_study):
    again = run_study(load_config(quick=True))
    assert json.dumps(results_dict(quick_study)) == json.dumps(results_dict(again))
    sims = quick_study.simulations
    assert set(sims) == set(SCENARIOS)
    for disturbed in ("", "_disturbed"):
        assert sims["hybrid" + disturbed].metrics["mse"] < sims["open_loop" + disturbed].metrics["mse"]
    # the swarm starts at the hand-tuned gains (particle 0), so it can only improve on them
    assert quick_study.tuning["crossover_pso"].fun <= sims["hybrid_hand"].metrics["mse"] * (1 + 1e-12)
    # the interference is bounded by its configured maximum amplitude
    assert abs(quick_study.interference.values).max() <= 0.02


def test_cli_writes_every_output(tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    for stem in ("fig03_stop_operator", "fig07_compensation_signal", "fig12_open_loop_disturbed_tracking",
                 "fig18_hybrid_disturbed_error", "pso_convergence"):
        assert {stem + ".png", stem + ".svg"} <= names
    assert len([n for n in names if n.endswith(".png")]) == 14
    res = json.loads((out / "results.json").read_text())
    for name in SCENARIOS:
        s = res["scenarios"][name]
        assert s["mse_unit"] == "mm^2" and s["mse"] == pytest.approx(s["rmse"] ** 2)
    assert res["config"]["quick"] is True and set(res["seeds"]) >= {"plant_noise", "interference"}
    report = (out / "report.md").read_text()
    assert "0.67 %" in report and "![fig14_hybrid_tracking](fig14_hybrid_tracking.png)" in report
    assert "hybrid_disturbed" in capsys.readouterr().out


def test_study_shows_scenario_table_and_error_rate_figure(quick_study):
    import re

    from matplotlib.figure import Figure

    html = quick_study._repr_html_()
    rows = dict((n, (v, u)) for n, v, u in re.findall(
        r"<tr><td>(.*?)</td><td>(.*?)</td><td>(.*?)</td></tr>", html))
    for name, res in quick_study.simulations.items():
        assert rows[f"{name}: error rate"] == (f"{res.metrics['error_rate_percent']:.4g}", "%")
        assert rows[f"{name}: MSE"][1] == "mm²"
    fig = quick_study.plot()
    assert isinstance(fig, Figure) and fig.axes[0].get_ylabel() == "error rate [%]"
    assert len(fig.axes[0].patches) == len(quick_study.simulations)
