"""``hystcomp simulate``: argument errors (exit 2, one line) and, with stand-ins for the MSMA
plant and the model loader (not merged yet), the whole path."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

import hystcomp.plants
from ._plants_for_tests import StaticPIPlant
from hystcomp.cli.main import main


@pytest.fixture
def model_file(tmp_path):
    path = tmp_path / "model.json"
    path.write_text("{}")
    return path


def _err_line(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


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
    assert match in _err_line(capsys)


def test_missing_model_and_out_are_refused(tmp_path, capsys):
    assert main(["simulate", "--out", str(tmp_path)]) == 2
    assert "--model" in _err_line(capsys)
    assert main(["simulate", "--model", str(tmp_path / "none.json"), "--out", "x"]) == 2
    assert "does not exist" in _err_line(capsys)


def test_bad_reference_file(model_file, tmp_path, capsys):
    bad = tmp_path / "ref.csv"
    bad.write_text("t,yd\n0,1,2\n")
    assert main(["simulate", "--model", str(model_file), "--reference", str(bad),
                 "--out", str(tmp_path / "o")]) == 2
    assert "reference file" in _err_line(capsys)


def test_whole_run_with_stand_ins(model_file, tmp_path, monkeypatch, capsys):
    plant = StaticPIPlant(input_range=(0.0, 2.0))
    monkeypatch.setattr(hystcomp.plants, "MSMAActuator", lambda: plant, raising=False)
    fake_io = types.ModuleType("hystcomp.model_io")
    fake_io.load_model = lambda path: plant.model.inverse().to_stop()
    monkeypatch.setitem(sys.modules, "hystcomp.model_io", fake_io)
    ref = tmp_path / "ref.csv"
    t = np.arange(500) * 1e-3
    np.savetxt(ref, np.column_stack([t, 0.4 * (1 - np.cos(2 * np.pi * 2 * t))]), delimiter=",",
               header="t,yd", comments="")
    out = tmp_path / "out"
    for ctrl in ("open-loop", "hybrid"):
        code = main(["simulate", "--controller", ctrl, "--model", str(model_file), "--reference",
                     str(ref), "--disturbance", "0.02", "--kp", "0.3", "--ki", "50", "--kd", "0",
                     "--out", str(out)])
        assert code == 0
        text = capsys.readouterr().out
        assert "error_rate_percent" in text and "mse" in text
    for name in ("signals.csv", "tracking.png", "loop.png", "error.png"):
        assert (out / name).stat().st_size > 0
    data = np.genfromtxt(out / "signals.csv", delimiter=",", names=True)
    np.testing.assert_allclose(data["e"], data["reference"] - data["y"], atol=1e-15)
    assert not list(out.glob(".*tmp"))
