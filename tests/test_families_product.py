"""The new model families in the product: model files, InverseFeedforward, simulate."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hystcomp import simulate, simulate_batch
from hystcomp.control import PID, HybridController, InverseFeedforward
from hystcomp.errors import DataFileError
from hystcomp.model_io import load_model, save_model
from hystcomp.models import (GeneralizedPIModel, KPModel, ModifiedPIModel, PreisachModel,
                             hysteron_grid)
from hystcomp.plants import PIPlant


def _forward_models() -> dict:
    a, b, h = hysteron_grid((0.0, 1.0), 6)
    w = np.linspace(0.1, 1.0, a.size)
    return {
        "mpi": ModifiedPIModel(1.0, [0.1, 0.3], [0.5, 0.2], [-0.5, 0.0, 0.4], [0.4, 1.0, -0.3],
                               0.05, 0.1, input_unit="V", output_unit="um"),
        "gpi": GeneralizedPIModel(0.5, [0.05, 0.2], [0.4, 0.3], 0.1,
                                  loading=(2.0, 1.0, 0.0, 0.0)),
        "gpi-bisection": GeneralizedPIModel(0.5, [0.05, 0.2], [0.4, 0.3], 0.1,
                                            loading=(2.0, 1.0, 0.0, 0.0),
                                            unloading=(2.0, 1.2, 0.1, 0.0),
                                            input_range=(0.0, 1.0)),
        "kp": KPModel(a, b, w, h, (0.0, 1.0), linear=0.1, offset=-0.2),
        "preisach": PreisachModel(a, b, w, (0.0, 1.0), linear=0.1),
    }


def _file_models() -> list:
    fwd = list(_forward_models().values())
    return fwd + [m.inverse() for m in fwd]


@pytest.mark.parametrize("model", _file_models(), ids=lambda m: type(m).__name__)
def test_model_files_round_trip_bitwise(model, tmp_path):
    path = save_model(model, tmp_path / "m.json", {"role": "forward"})
    doc = json.loads(path.read_text())
    assert doc["model_type"] == type(model).__name__
    back = load_model(path)
    assert type(back) is type(model) and back == model
    x = 0.5 + 0.4 * np.sin(np.linspace(0.0, 9.0, 90))
    assert np.array_equal(back(x), model(x))


@pytest.mark.parametrize("field, value, message", [
    ("p0", "one", r"field 'p0' has the wrong type \(str\)"),
    ("thresholds", [0.1, None], r"thresholds\[1\] must be a finite number"),
    ("dead_zone_weights", None, r"field 'dead_zone_weights' has the wrong type"),
    ("bogus", 1.0, r"unknown field 'bogus' of ModifiedPIModel"),
    ("input_unit", 3, r"field 'input_unit' has the wrong type \(int\)"),
])
def test_a_corrupt_model_file_is_refused_naming_the_field(field, value, message, tmp_path):
    path = save_model(_forward_models()["mpi"], tmp_path / "m.json")
    doc = json.loads(path.read_text())
    doc[field] = value
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match=message):
        load_model(path)


def test_missing_fields_and_nested_forward_models_are_named(tmp_path):
    path = save_model(_forward_models()["kp"], tmp_path / "kp.json")
    doc = json.loads(path.read_text())
    del doc["ramp_width"]
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match="missing field 'ramp_width' of KPModel"):
        load_model(path)
    path = save_model(_forward_models()["kp"].inverse(), tmp_path / "inv.json")
    doc = json.loads(path.read_text())
    doc["forward"]["weights"][0] = "x"
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match=r"forward: weights\[0\] must be a finite number"):
        load_model(path)
    doc["forward"] = {"model_type": "PIModel"}
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match="forward.model_type' of BisectionInverse must be"):
        load_model(path)
    # a value the constructor refuses: load_model names the file and the parameter
    path = save_model(_forward_models()["kp"], tmp_path / "kp.json")
    doc = json.loads(path.read_text())
    doc["ramp_width"] = -1.0
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match="kp.json: invalid model parameters: ramp_width"):
        load_model(path)


def test_kernel_starts_from_a_given_state_in_the_models_own_format():
    m = _forward_models()["mpi"]
    x = np.array([0.0, 0.8, 0.3, 0.6])
    _, reached = m.run(x[:2])
    k = m.kernel(reached)
    state = k.initial_state
    stepped = [k.step(float(v), k.params, state) for v in x[2:]]
    assert np.array_equal(stepped, m(x[2:], reached))
    assert np.array_equal(m.kernel().initial_state, m.initial_state())
    with pytest.raises(Exception, match="state of ModifiedPIModel"):
        m.kernel(np.zeros(m.n_state + 1))


# analytical inverses to round-off; bisection inverses to their tolerance (1e-12 of the
# input range) times the largest one-step slope of the model (< 3 here), plus round-off
BOUNDS = {"mpi": 1e-9, "gpi": 1e-9, "gpi-bisection": 1e-9, "kp": 1e-9, "preisach": 1e-9}


@pytest.mark.parametrize("name", list(BOUNDS))
def test_from_model_compensates_a_plant_of_the_model_exactly(name):
    model = _forward_models()[name]
    rng = np.random.default_rng(3)
    x = np.clip(0.5 + np.cumsum(rng.normal(0.0, 0.06, 400)), 0.0, 1.0)
    x[0] = 0.0
    reference = model(x)
    ff = InverseFeedforward.from_model(model)
    res = simulate(PIPlant(model), ff, reference, sample_time=1.0)
    assert res.engine == "compiled"
    err = np.max(np.abs(res.y - reference)) / np.ptp(reference)
    assert err <= BOUNDS[name], err


@pytest.mark.parametrize("name", list(BOUNDS))
def test_hybrid_with_a_family_feedforward_runs_in_simulate_and_simulate_batch(name):
    model = _forward_models()[name]
    t = np.arange(300)
    reference = model(0.5 - 0.45 * np.cos(2 * np.pi * t / 150))
    g = 1.0 / np.ptp(reference)  # gains in input units per output range
    ctrl = HybridController(InverseFeedforward.from_model(model), PID(0.2 * g, 5.0 * g, 0.0, 1e-3))
    plant = PIPlant(model)
    one = simulate(plant, ctrl, reference, sample_time=1e-3)
    assert one.engine == "compiled"
    assert np.max(np.abs(one.e)) <= 0.05 * np.ptp(reference)
    gains = np.array([[0.2 * g, 5.0 * g, 0.0], [0.0, 0.0, 0.0]])
    batch = simulate_batch(plant, ctrl, reference, gains, sample_time=1e-3,
                           return_signals=True)
    assert np.array_equal(batch.y[0], one.y) and np.array_equal(batch.u[0], one.u)
    # with zero PID gains the loop is the exact feedforward alone
    assert np.max(np.abs(batch.y[1] - reference)) <= 1e-9 * np.ptp(reference)
