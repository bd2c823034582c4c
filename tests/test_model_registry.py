"""Model files by registry: schema-version-1 files of the earlier writer load unchanged; a model
type registers itself; the registry refuses what it cannot write or read."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hystcomp.errors import DataFileError
from hystcomp.model_io import load_model, register_model, registered_models, save_model
from hystcomp.models import PIModel, StopPIModel

# written by the previous save_model (f9af1e8), byte for byte
LEGACY = """{
 "format": "hystcomp-model",
 "schema_version": 1,
 "model_type": "StopPIModel",
 "linear_weight": 0.75,
 "thresholds": [
  0.1,
  0.2
 ],
 "weights": [
  0.5,
  -0.125
 ],
 "offset": -0.5,
 "input_unit": "mm",
 "output_unit": "T",
 "provenance": {
  "n": 3
 }
}
"""


def test_legacy_file_loads_unchanged_and_is_written_back_identically(tmp_path):
    p = tmp_path / "old.json"
    p.write_text(LEGACY, encoding="utf-8")
    m = load_model(p)
    assert m == StopPIModel(0.75, [0.1, 0.2], [0.5, -0.125], -0.5, input_unit="mm",
                            output_unit="T")
    again = save_model(m, tmp_path / "new.json", provenance={"n": 3})
    assert again.read_text(encoding="utf-8") == LEGACY


def test_builtin_types_are_registered_by_their_class():
    types = registered_models()
    assert types["PIModel"] is PIModel and types["StopPIModel"] is StopPIModel
    assert PIModel.model_type == "PIModel"


class Gain:
    def __init__(self, g):
        self.g = g

    def to_dict(self):
        return {"g": self.g}

    @classmethod
    def from_dict(cls, doc):
        if "g" not in doc:
            raise DataFileError("missing field 'g'")
        return cls(doc["g"])


def test_a_registered_type_round_trips_and_errors_name_the_file(tmp_path):
    register_model("TestGain")(Gain)
    p = save_model(Gain(2.5), tmp_path / "g.json")
    assert json.loads(p.read_text())["model_type"] == "TestGain"
    assert load_model(p).g == 2.5
    doc = json.loads(p.read_text())
    del doc["g"]
    p.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match=r"g\.json: missing field 'g'"):
        load_model(p)


def test_registry_refusals():
    class NoDict:
        pass

    with pytest.raises(TypeError, match="must define to_dict"):
        register_model()(NoDict)
    with pytest.raises(TypeError, match="must be of a registered model type"):
        save_model(np.zeros(3), "unused.json")

    class Other(Gain):
        pass

    with pytest.raises(ValueError, match="already taken: 'PIModel' is hystcomp.models.pi.PIModel"):
        register_model("PIModel")(Other)
