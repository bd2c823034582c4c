"""Controller gain files: the PID settings that ``hystcomp tune`` writes and others read.

Layout (``schema_version`` 1)::

    {"format": "hystcomp-gains", "schema_version": 1,
     "kp": ..., "ki": ..., "kd": ..., "sample_time": ..., "form": "positional" | "incremental",
     "anti_windup": "conditional" | "back-calculation" | null, "tracking_time": ... | null,
     "u_min": ... | null, "u_max": ... | null, "input_unit": "...", "output_unit": "...",
     "provenance": {... tuner, seed, cost, model file ...}}

``u_min``/``u_max`` are the saturation of the total command (``null`` = unbounded). Gains are
in input unit per output unit (``kp``), per second (``ki``) and times second (``kd``). Floats are
written with ``repr`` precision, so loading gives bitwise the same values. Writes are atomic.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from ._jsonfile import read_versioned_json, write_json_document
from .errors import DataFileError

__all__ = ["GAINS_SCHEMA_VERSION", "save_gains", "load_gains"]

GAINS_SCHEMA_VERSION = 1
_FORMAT = "hystcomp-gains"
_FORMS = ("positional", "incremental")
_ANTI_WINDUP = ("conditional", "back-calculation", None)


def _finite(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _unbounded_as_none(limit: Any, infinity: float) -> Any:
    """``None`` for an absent limit or the matching infinity (stored as JSON null)."""
    return None if limit is None or (not _finite(limit) and limit == infinity) else limit


def save_gains(path: str | os.PathLike, *, kp: float, ki: float, kd: float,
               sample_time: float, form: str = "positional",
               anti_windup: str | None = "conditional", tracking_time: float | None = None,
               u_min: float | None = None, u_max: float | None = None, input_unit: str = "",
               output_unit: str = "", provenance: dict[str, Any] | None = None) -> Path:
    """Write a gains file (layout in the module docstring); returns the path written."""
    doc = {"format": _FORMAT, "schema_version": GAINS_SCHEMA_VERSION,
           "kp": kp, "ki": ki, "kd": kd, "sample_time": sample_time, "form": form,
           "anti_windup": anti_windup, "tracking_time": tracking_time,
           "u_min": _unbounded_as_none(u_min, -math.inf),
           "u_max": _unbounded_as_none(u_max, math.inf),
           "input_unit": input_unit, "output_unit": output_unit,
           "provenance": dict(provenance or {})}
    _check(doc, Path(path))
    for key in ("kp", "ki", "kd", "sample_time", "tracking_time", "u_min", "u_max"):
        if doc[key] is not None:
            doc[key] = float(doc[key])
    return write_json_document(path, doc, "save_gains")


def _check(doc: dict, p: Path) -> None:
    for key in ("kp", "ki", "kd"):
        if not _finite(doc.get(key)):
            raise DataFileError(f"{p}: {key} must be a finite number; got {doc.get(key)!r}")
    ts = doc.get("sample_time")
    if not (_finite(ts) and ts > 0):
        raise DataFileError(f"{p}: sample_time must be a finite number > 0; got {ts!r}")
    if doc.get("form") not in _FORMS:
        raise DataFileError(f"{p}: form must be one of {list(_FORMS)}; got {doc.get('form')!r}")
    if doc.get("anti_windup") not in _ANTI_WINDUP:
        raise DataFileError(f"{p}: anti_windup must be one of {list(_ANTI_WINDUP)}; got "
                            f"{doc.get('anti_windup')!r}")
    tt = doc.get("tracking_time")
    if tt is not None and not (_finite(tt) and tt > 0):
        raise DataFileError(f"{p}: tracking_time must be null or a finite number > 0; "
                            f"got {tt!r}")
    lo, hi = doc.get("u_min"), doc.get("u_max")
    for key, v in (("u_min", lo), ("u_max", hi)):
        if v is not None and not _finite(v):
            raise DataFileError(f"{p}: {key} must be null or a finite number; got {v!r}")
    if lo is not None and hi is not None and not lo < hi:
        raise DataFileError(f"{p}: u_min must be < u_max; got u_min = {lo!r}, u_max = {hi!r}")
    for key in ("input_unit", "output_unit"):
        if not isinstance(doc.get(key), str):
            raise DataFileError(f"{p}: {key} must be a string; got {doc.get(key)!r}")
    if not isinstance(doc.get("provenance"), dict):
        raise DataFileError(f"{p}: provenance must be an object; got {doc.get('provenance')!r}")


def load_gains(path: str | os.PathLike) -> dict[str, Any]:
    """Read and validate a gains file; returns its mapping (layout in the module docstring).

    Raises
    ------
    DataFileError
        Missing or unreadable file, not JSON, not a gains file, another schema version, or a
        field that breaks its rule; the message names the file and the field.
    """
    p = Path(path)
    doc = read_versioned_json(p, "gains", _FORMAT, GAINS_SCHEMA_VERSION)
    doc.setdefault("provenance", {})
    _check(doc, p)
    return doc
