"""``hystcomp excite --plant-model FILE``: a forward model file as the plant of the
experiment. The record is the library's (the excitation over the file's identified input
range, through :class:`~hystcomp.plants.PIPlant` of the model) and its output is the model's
own output of the recorded input, bitwise (noise-free); a timed model runs at its sample
time, which ``--sample-time`` must agree with; refusals in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hystcomp.cli.main import main
from hystcomp.datasets import load_csv
from hystcomp.experiments import identification_excitation, record, step_hold_excitation
from hystcomp.model_io import save_model
from hystcomp.models import PIModel, RatePIModel, StopPIModel
from hystcomp.plants import PIPlant

from ._cli import error_line

RANGE = [0.0, 1.2]


def _pi() -> PIModel:
    return PIModel(0.4, [0.0, 0.2, 0.5], [0.6, 0.3, 0.2], 0.1, input_unit="V",
                   output_unit="um")


def _rate_pi() -> RatePIModel:
    return RatePIModel(0.4, [0.0, 0.2, 0.5], [0.6, 0.3, 0.2], 2e-2, 1e-3,
                       rate_time_constant=1e-2, input_unit="V", output_unit="um")


def _file(tmp_path: Path, model, **provenance) -> Path:
    path = tmp_path / "plant.json"
    save_model(model, path, {"role": "forward", "input_range": RANGE, **provenance})
    return path


def test_a_rate_independent_model_is_the_plant_at_the_sample_time_given(tmp_path, capsys):
    path = _file(tmp_path, _pi())
    out = tmp_path / "e.csv"
    assert main(["excite", "--plant-model", str(path), "--sample-time", "1e-3", "--periods",
                 "2", "--frequency", "5", "-o", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"{path}: 400 samples over 0.399 s; u in [0, "
                                              f"1.2] V")
    data = load_csv(out)
    u = identification_excitation(tuple(RANGE), 1e-3, frequency=5.0, periods=2,
                                  full_periods=2, floor=0.1)
    np.testing.assert_array_equal(data.u, u.values)
    # noise-free: the model's own output of the input (an independent run of the model)
    np.testing.assert_array_equal(data.y, _pi()(u.values))
    assert (data.input_unit, data.output_unit) == ("V", "um")
    assert out.read_text() == record(PIPlant(_pi(), tuple(RANGE), sample_time=1e-3),
                                     u).to_csv_text()


def test_without_a_sample_time_a_rate_independent_model_runs_at_the_default(tmp_path):
    from hystcomp.plants import DEFAULT_SAMPLE_TIME

    out = tmp_path / "e.csv"
    assert main(["excite", "--plant-model", str(_file(tmp_path, _pi())), "--signal", "steps",
                 "--hold", "0.001", "--levels", "5", "-o", str(out)]) == 0
    data = load_csv(out)
    assert data.sample_time == pytest.approx(DEFAULT_SAMPLE_TIME)
    u = step_hold_excitation(tuple(RANGE), DEFAULT_SAMPLE_TIME, hold=1e-3, levels=5, seed=1)
    np.testing.assert_array_equal(data.u, u.values)
    np.testing.assert_array_equal(data.y, _pi()(u.values))


def test_a_timed_model_runs_at_its_own_sample_time(tmp_path, capsys):
    path = _file(tmp_path, _rate_pi())
    out = tmp_path / "e.csv"
    assert main(["excite", "--plant-model", str(path), "--signal", "multirate",
                 "--frequencies", "1,10", "--periods", "2", "-o", str(out)]) == 0
    data = load_csv(out)
    assert data.sample_time == pytest.approx(1e-3) and len(data) == 2000 + 200
    np.testing.assert_array_equal(data.y, _rate_pi()(data.u))
    # its loops widen with the rate: the rate-dependent thresholds, printed per rate
    widths = [float(line.split()[5]) for line in capsys.readouterr().out.splitlines()
              if line.startswith("loop width at")]
    assert len(widths) == 2 and widths[1] > widths[0]
    # the same sample time given explicitly is accepted, another refused in one line
    assert main(["excite", "--plant-model", str(path), "--sample-time", "1e-3", "--periods",
                 "1", "-o", str(tmp_path / "same.csv")]) == 0
    capsys.readouterr()
    assert main(["excite", "--plant-model", str(path), "--sample-time", "2e-3", "-o",
                 str(tmp_path / "x.csv")]) == 2
    line = error_line(capsys)
    assert "sample_time mismatch in hystcomp excite" in line and "--plant-model" in line
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("case, message", [
    ("inverse", "holds an inverse model (y -> u); excite drives a forward model (u -> y)"),
    ("no range", "records no input range, which the excitation spans"),
    ("both", "give --plant or --plant-model, not both"),
    ("missing", "Invalid value for '--plant-model': File"),
])
def test_refusals_are_one_line(case, message, tmp_path, capsys):
    if case == "inverse":
        path = tmp_path / "inv.json"
        save_model(StopPIModel(1.0, [0.0, 0.2], [0.5, 0.2]), path, {"input_range": RANGE})
    elif case == "no range":
        path = tmp_path / "bare.json"
        save_model(_pi(), path)
    else:
        path = _file(tmp_path, _pi()) if case == "both" else tmp_path / "nope.json"
    extra = ["--plant", "msma"] if case == "both" else []
    out = tmp_path / "e.csv"
    assert main(["excite", "--plant-model", str(path), *extra, "-o", str(out)]) == 2
    assert message in error_line(capsys)
    assert not out.exists()
