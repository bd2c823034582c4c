"""Reading the versioned JSON files of hystcomp (model files, gain files)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ._atomic import atomic_write
from ._textio import read_json
from .errors import DataFileError


def write_json_document(path: str | os.PathLike, doc: dict, owner: str) -> Path:
    """Write ``doc`` as indented JSON (finite numbers only), atomically; returns the path.

    A document that JSON cannot hold (in practice: the user's ``provenance``) raises
    :class:`DataFileError` naming ``owner``.
    """
    try:
        text = json.dumps(doc, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise DataFileError(f"provenance of {owner} must be JSON-serialisable with finite "
                            f"numbers; {exc}") from None
    return atomic_write(path, text + "\n")


def read_versioned_json(path: str | os.PathLike, kind: str, fmt: str, version: int) -> dict:
    """The document of a ``{"format": fmt, "schema_version": version, ...}`` JSON file.

    Raises
    ------
    DataFileError
        Missing file, not UTF-8, not JSON (or beyond the limits of
        :func:`hystcomp._textio.read_json`), another ``format`` or ``schema_version``; the
        message starts with the path and names the ``kind`` of file ("model", "gains").
    """
    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{p}: no such {kind} file")
    doc = read_json(p, f"{kind} file")
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise DataFileError(f"{p}: not a hystcomp {kind} file (missing \"format\": \"{fmt}\")")
    if doc.get("schema_version") != version:
        raise DataFileError(f"{p}: incompatible schema_version {doc.get('schema_version')!r}; "
                            f"this hystcomp reads schema_version {version}")
    return doc
