"""Gain files: round trip, and every field rule refused with the file and field named."""

import json

import pytest

from hystcomp.errors import DataFileError
from hystcomp.gains_io import load_gains, save_gains

GOOD = dict(kp=0.3, ki=200.0, kd=1e-4, sample_time=1e-4, form="incremental",
            anti_windup="back-calculation", tracking_time=2e-4, u_min=0.0, u_max=0.7,
            input_unit="T", output_unit="mm", provenance={"seed": 3})


def test_round_trip_is_bitwise(tmp_path):
    p = tmp_path / "g.json"
    vals = dict(GOOD, kp=0.1 + 0.2)  # a float with no short decimal form
    save_gains(p, **vals)
    doc = load_gains(p)
    for key, value in vals.items():
        assert doc[key] == value
    assert doc["format"] == "hystcomp-gains" and doc["schema_version"] == 1


def test_infinite_limits_are_stored_as_null(tmp_path):
    p = save_gains(tmp_path / "g.json", kp=1, ki=0, kd=0, sample_time=1.0,
                   u_min=float("-inf"), u_max=float("inf"))
    assert json.loads(p.read_text())["u_min"] is None
    assert load_gains(p)["u_max"] is None


@pytest.mark.parametrize("key, value, match", [
    ("kp", float("nan"), "kp must be a finite number"),
    ("ki", "1", "ki must be a finite number"),
    ("kd", True, "kd must be a finite number"),
    ("sample_time", 0.0, "sample_time must be a finite number > 0"),
    ("form", "velocity", "form must be one of"),
    ("anti_windup", "clamp", "anti_windup must be one of"),
    ("tracking_time", -1.0, "tracking_time must be null or a finite number > 0"),
    ("u_max", 0.0, "u_min must be < u_max"),
    ("input_unit", 3, "input_unit must be a string"),
])
def test_save_refuses_each_rule(tmp_path, key, value, match):
    with pytest.raises(DataFileError, match=match):
        save_gains(tmp_path / "g.json", **dict(GOOD, **{key: value}))
    assert not (tmp_path / "g.json").exists()


def _write(tmp_path, doc):
    p = tmp_path / "g.json"
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d.pop("format"), "not a hystcomp gains file"),
    (lambda d: d.update(schema_version=2), "incompatible schema_version 2"),
    (lambda d: d.update(kp=None), "kp must be a finite number"),
    (lambda d: d.update(u_min=0.8), "u_min must be < u_max"),
    (lambda d: d.update(provenance=[]), "provenance must be an object"),
])
def test_load_refuses_bad_fields(tmp_path, mutate, match):
    save_gains(tmp_path / "g.json", **GOOD)
    doc = json.loads((tmp_path / "g.json").read_text())
    mutate(doc)
    with pytest.raises(DataFileError, match=match):
        load_gains(_write(tmp_path, doc))


def test_load_refuses_missing_corrupt_and_binary(tmp_path):
    with pytest.raises(DataFileError, match="no such gains file"):
        load_gains(tmp_path / "absent.json")
    with pytest.raises(DataFileError, match="line 1, column 2: invalid JSON"):
        load_gains(_write(tmp_path, "{not json"))
    (tmp_path / "b.json").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(DataFileError, match="not a text"):
        load_gains(tmp_path / "b.json")
