"""Model files: JSON with a schema version, the model parameters, units and provenance.

Layout (``schema_version`` 1)::

    {"format": "hystcomp-model", "schema_version": 1, "model_type": "PIModel" | "StopPIModel",
     "linear_weight": p0 or a, "thresholds": [...], "weights": [...], "offset": c,
     "input_unit": "...", "output_unit": "...",
     "provenance": {... data file, sha256, fit settings, fit metrics ...}}

Floats are written with ``repr`` precision (Python's shortest round-trip form), so loading gives
bitwise the same parameters. Writes are atomic (:func:`hystcomp._atomic.atomic_write`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from ._atomic import atomic_write
from ._textio import read_json
from .errors import DataFileError, HystcompError
from .models import PIModel, StopPIModel

__all__ = ["SCHEMA_VERSION", "save_model", "load_model", "read_provenance"]

SCHEMA_VERSION = 1
_FORMAT = "hystcomp-model"
_TYPES = {"PIModel": PIModel, "StopPIModel": StopPIModel}


def save_model(model: PIModel | StopPIModel, path: str | os.PathLike,
               provenance: dict[str, Any] | None = None) -> Path:
    """Write ``model`` (a :class:`PIModel` or :class:`StopPIModel`) to ``path`` as JSON.

    ``provenance`` is any JSON-serialisable mapping (data file, its sha256, fit settings, fit
    metrics, ...). Returns the path written.
    """
    kind = type(model).__name__
    if kind not in _TYPES:
        raise TypeError(f"model of save_model must be a PIModel or StopPIModel; got {kind}")
    doc = {
        "format": _FORMAT, "schema_version": SCHEMA_VERSION, "model_type": kind,
        "linear_weight": model._linear, "thresholds": model.thresholds.tolist(),
        "weights": model.weights.tolist(), "offset": model.offset,
        "input_unit": model.input_unit, "output_unit": model.output_unit,
        "provenance": dict(provenance or {}),
    }
    try:
        text = json.dumps(doc, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise DataFileError(f"provenance of save_model must be JSON-serialisable with finite "
                            f"numbers; {exc}") from None
    return atomic_write(path, text + "\n")


def _read(path) -> dict:
    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{p}: no such model file")
    doc = read_json(p, "model file")
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise DataFileError(f"{p}: not a hystcomp model file (missing \"format\": "
                            f"\"{_FORMAT}\")")
    version = doc.get("schema_version")
    if version != SCHEMA_VERSION:
        raise DataFileError(f"{p}: incompatible schema_version {version!r}; this hystcomp reads "
                            f"schema_version {SCHEMA_VERSION}")
    return doc


def _field(doc, key, kinds, p):
    if key not in doc:
        raise DataFileError(f"{p}: missing field {key!r}")
    value = doc[key]
    if not isinstance(value, kinds) or isinstance(value, bool):
        raise DataFileError(f"{p}: field {key!r} has the wrong type "
                            f"({type(value).__name__})")
    return value


def _number_list(doc, key, p) -> list[float]:
    values = _field(doc, key, list, p)
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise DataFileError(f"{p}: {key}[{i}] must be a finite number; got {v!r}")
    return values


def load_model(path: str | os.PathLike) -> PIModel | StopPIModel:
    """Read a model written by :func:`save_model`.

    Raises
    ------
    DataFileError
        If the file is missing, not JSON, not a model file, of another schema version, of an
        unknown model type, or holds invalid parameters; the message names the file and field.
    """
    p = Path(path)
    doc = _read(p)
    kind = _field(doc, "model_type", str, p)
    if kind not in _TYPES:
        raise DataFileError(f"{p}: unknown model_type {kind!r}; expected one of "
                            f"{sorted(_TYPES)}")
    linear = _field(doc, "linear_weight", (int, float), p)
    offset = _field(doc, "offset", (int, float), p)
    thresholds = _number_list(doc, "thresholds", p)
    weights = _number_list(doc, "weights", p)
    units = [_field(doc, k, str, p) for k in ("input_unit", "output_unit")]
    try:
        return _TYPES[kind](float(linear), thresholds, weights, float(offset),
                            input_unit=units[0], output_unit=units[1])
    except HystcompError as exc:
        raise DataFileError(f"{p}: invalid model parameters: {exc}") from None


def read_provenance(path: str | os.PathLike) -> dict[str, Any]:
    """The ``provenance`` mapping of a model file (validated like :func:`load_model`)."""
    p = Path(path)
    load_model(p)
    prov = _read(p).get("provenance", {})
    if not isinstance(prov, dict):
        raise DataFileError(f"{p}: field 'provenance' has the wrong type ({type(prov).__name__})")
    return prov
