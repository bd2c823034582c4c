"""``hystcomp simulate``: argument errors (exit 2, one line) and the whole path end to end:
an inverse identified on an MSMA experiment, or a forward PI model file as the plant."""

from __future__ import annotations

import re

import numpy as np
import pytest

from hystcomp.cli.main import main
from hystcomp.experiments import identification_excitation, identify_inverse, record
from hystcomp.model_io import save_model
from hystcomp.plants import MSMAActuator

from ._plants_for_tests import demo_model
from ._cli import error_line


@pytest.fixture
def model_file(tmp_path):
    path = tmp_path / "model.json"
    path.write_text("{}")
    return path


@pytest.mark.parametrize("extra,match", [
    (["--plant", "piezo"], "Invalid value for '--plant'"),
    (["--controller", "pid"], "Invalid value for '--controller'"),
    (["--reference", "nofile.csv"], "--reference"),
    (["--disturbance", "abc"], "--disturbance"),
    (["--disturbance", "-1"], "amplitude must be finite and >= 0"),
    (["--sample-time", "0"], "--sample-time"),
])
def test_argument_errors_exit_2_with_one_line(extra, match, model_file, tmp_path, capsys):
    argv = ["simulate", "--model", str(model_file), "--out", str(tmp_path / "o"), *extra]
    assert main(argv) == 2
    assert match in error_line(capsys)


def test_missing_model_and_out_are_refused(tmp_path, capsys):
    assert main(["simulate", "--out", str(tmp_path)]) == 2
    assert "--model" in error_line(capsys)
    assert main(["simulate", "--model", str(tmp_path / "none.json"), "--out", "x"]) == 2
    assert "does not exist" in error_line(capsys)


def test_bad_reference_file(model_file, tmp_path, capsys):
    bad = tmp_path / "ref.csv"
    bad.write_text("t,yd\n0,1,2\n")
    assert main(["simulate", "--model", str(model_file), "--reference", str(bad),
                 "--out", str(tmp_path / "o")]) == 2
    assert "reference file" in error_line(capsys)


def test_file_that_is_not_a_model_is_refused(model_file, tmp_path, capsys):
    assert main(["simulate", "--model", str(model_file), "--duration", "0.01",
                 "--out", str(tmp_path / "o")]) == 2
    assert "not a hystcomp model file" in error_line(capsys)


def _metrics(text: str) -> dict[str, float]:
    found = dict(re.findall(r"^\s+(\w+)\s+(\S+)", text, flags=re.M))
    return {k: float(v) for k, v in found.items()}


def _check_outputs(out, n):
    for name in ("signals.csv", "tracking.png", "loop.png", "error.png"):
        assert (out / name).stat().st_size > 0
    assert not list(out.glob(".*tmp"))
    data = np.genfromtxt(out / "signals.csv", delimiter=",", names=True)
    assert data.size == n
    np.testing.assert_array_equal(data["e"], data["reference"] - data["y"])
    return data


@pytest.fixture(scope="module")
def msma_inverse_file(tmp_path_factory):
    plant = MSMAActuator(seed=1)
    data = record(plant, identification_excitation(plant.input_range, 1e-4))
    inv = identify_inverse(data, n_operators=150, solver="seminormal").model
    return save_model(inv, tmp_path_factory.mktemp("model") / "inverse.json")


def test_msma_end_to_end_with_identified_inverse(msma_inverse_file, tmp_path, capsys):
    metrics = {}
    for ctrl in ("open-loop", "hybrid"):
        out = tmp_path / ctrl
        code = main(["simulate", "--plant", "msma", "--controller", ctrl, "--model",
                     str(msma_inverse_file), "--duration", "0.5", "--disturbance", "0.02",
                     "--out", str(out)])
        text = capsys.readouterr().out
        assert code == 0, text
        metrics[ctrl] = _metrics(text)
        assert set(metrics[ctrl]) == {"error_rate_percent", "mse", "rmse", "mae",
                                      "max_abs_error", "nrmse_percent"}
        data = _check_outputs(out, 5000)
        # the default sine: one-sided on [0.05, 0.95] mm at 1 Hz, 1e-4 s steps
        assert data["reference"].min() == pytest.approx(0.05)
        assert data["reference"][-1] == pytest.approx(0.95, abs=1e-6)
        assert np.mean((data["e"]) ** 2) == pytest.approx(metrics[ctrl]["mse"], rel=1e-5)
        assert 0.0 <= data["u"].min() and data["u"].max() <= 0.7
    assert metrics["hybrid"]["mse"] < metrics["open-loop"]["mse"]


def test_pi_plant_from_forward_model_file_tracks_at_round_off(tmp_path, capsys):
    path = save_model(demo_model(), tmp_path / "forward.json")
    out = tmp_path / "o"
    assert main(["simulate", "--plant", "pi", "--controller", "open-loop", "--model", str(path),
                 "--amplitude", "0.8", "--duration", "0.05", "--out", str(out)]) == 0
    assert _metrics(capsys.readouterr().out)["max_abs_error"] < 1e-12
    _check_outputs(out, 500)


def test_model_of_the_wrong_kind_or_units_is_refused(msma_inverse_file, tmp_path, capsys):
    assert main(["simulate", "--plant", "pi", "--model", str(msma_inverse_file),
                 "--out", str(tmp_path / "o")]) == 2
    assert "forward PIModel" in error_line(capsys)
    # a forward model in T -> mm inverted gives mm -> T: fine; one in mm -> T is refused
    bad = save_model(demo_model().inverse(), tmp_path / "backwards.json")
    assert main(["simulate", "--plant", "msma", "--model", str(bad),
                 "--out", str(tmp_path / "o")]) == 2
    assert "must map mm to T" in error_line(capsys)
