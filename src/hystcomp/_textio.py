"""Reading text inputs (JSON, TOML, CSV) with limits and errors that name the file and place.

Every problem is raised as the caller's error class (``DataFileError`` for data and model
files, ``ConfigError`` for configurations) with the file name and the line and column of the
problem: bytes that are not UTF-8, a NUL character (a binary file), invalid syntax, a number
literal over :data:`MAX_NUMBER_CHARS` characters, nesting over :data:`MAX_DEPTH` levels, a CSV
field over the csv module's field limit, or a file too large for the memory limit
(:mod:`hystcomp._limits`).
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import tomllib
from pathlib import Path
from typing import Any

from ._limits import check_memory, text_bytes
from .errors import DataFileError, HystcompError

__all__ = ["MAX_DEPTH", "MAX_NUMBER_CHARS", "read_text", "read_json", "read_toml",
           "read_csv_rows"]

#: Deepest nesting of arrays / objects accepted in JSON and TOML inputs.
MAX_DEPTH = 64
#: Longest number literal accepted in JSON inputs (a float64 needs at most 24 characters).
MAX_NUMBER_CHARS = 100

# brackets outside strings: a JSON / TOML string literal, a TOML comment, or one bracket
_TOKENS = re.compile(r'"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*|[\[\]{}]')


def _where(text: str, index: int) -> str:
    line = text.count("\n", 0, index) + 1
    column = index - (text.rfind("\n", 0, index) + 1) + 1
    return f"line {line}, column {column}"


def read_text(path: str | os.PathLike, what: str,
              error: type[HystcompError] = DataFileError) -> str:
    """The UTF-8 text of the file ``path`` (a BOM is dropped).

    ``what`` names the file's role in messages ("model file"). Raises ``error`` for a missing
    or unreadable file, one over the memory limit, bytes that are not UTF-8 and NUL characters.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if not p.is_file():
            raise error(f"{p}: not a file (a {what} is expected)")
    except (OSError, ValueError) as exc:
        raise error(f"{p}: cannot read the {what}: {getattr(exc, 'strerror', None) or exc}") \
            from None
    check_memory(text_bytes(size), f"reading the {what} {p} ({size} bytes)")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise error(f"{p}: cannot read the {what}: {exc.strerror}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        head = data[:exc.start].decode("utf-8", errors="replace")
        raise error(f"{p}: {_where(head, len(head))}: not a text (UTF-8) file: byte "
                    f"0x{data[exc.start]:02x} is not UTF-8 (a binary file, or another "
                    f"encoding: save the {what} as UTF-8)") from None
    nul = text.find("\x00")
    if nul >= 0:
        raise error(f"{p}: {_where(text, nul)}: not a text (UTF-8) file: NUL character (a "
                    f"binary file?)") from None
    return text


def _check_depth(text: str, p: Path, kind: str, error: type[HystcompError]) -> None:
    depth = 0
    for m in _TOKENS.finditer(text):
        tok = m.group()
        if tok in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise error(f"{p}: {_where(text, m.start())}: {kind} nested deeper than "
                            f"{MAX_DEPTH} levels")
        elif tok in "]}":
            depth -= 1


class _Refused(Exception):
    def __init__(self, literal: str, reason: str) -> None:
        super().__init__(literal, reason)
        self.literal, self.reason = literal, reason


def _number(kind):
    def parse(literal: str):
        if len(literal) > MAX_NUMBER_CHARS:
            raise _Refused(literal, f"number literal of {len(literal)} characters (at most "
                                    f"{MAX_NUMBER_CHARS})")
        return kind(literal)
    return parse


def _constant(literal: str):
    raise _Refused(literal, f"{literal} is not a JSON number")


def read_json(path: str | os.PathLike, what: str,
              error: type[HystcompError] = DataFileError) -> Any:
    """The JSON document of ``path``; refuses NaN / Infinity literals, over-long numbers and
    deep nesting, naming the line and column."""
    p = Path(path)
    text = read_text(p, what, error)
    _check_depth(text, p, "JSON", error)
    try:
        return json.loads(text, parse_int=_number(int), parse_float=_number(float),
                          parse_constant=_constant)
    except _Refused as exc:
        raise error(f"{p}: {_where(text, max(text.find(exc.literal), 0))}: {exc.reason}") \
            from None
    except json.JSONDecodeError as exc:
        raise error(f"{p}: line {exc.lineno}, column {exc.colno}: invalid JSON ({exc.msg})") \
            from None
    except (RecursionError, ValueError) as exc:
        raise error(f"{p}: invalid JSON ({type(exc).__name__}: {exc})") from None


def read_toml(path: str | os.PathLike, what: str,
              error: type[HystcompError] = DataFileError) -> dict[str, Any]:
    """The TOML document of ``path``, with the same limits as :func:`read_json`."""
    p = Path(path)
    text = read_text(p, what, error)
    _check_depth(text, p, "TOML", error)
    try:
        return tomllib.loads(text, parse_float=_number(float))
    except _Refused as exc:
        raise error(f"{p}: {_where(text, max(text.find(exc.literal), 0))}: {exc.reason}") \
            from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: invalid TOML: {exc}") from None
    except (RecursionError, ValueError) as exc:  # e.g. an integer over 4300 digits
        raise error(f"{p}: invalid TOML ({type(exc).__name__}: {exc})") from None


def read_csv_rows(path: str | os.PathLike, what: str = "CSV file", *, delimiter: str = ",",
                  error: type[HystcompError] = DataFileError) -> list[tuple[int, list[str]]]:
    """``[(line number, cells), ...]`` of the CSV file ``path`` (1-based physical line at the
    end of each row); refuses fields over the csv module's field limit naming the line."""
    p = Path(path)
    text = read_text(p, what, error)
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter, strict=True)
    rows = []
    try:
        for row in reader:
            rows.append((reader.line_num, row))
    except csv.Error as exc:
        raise error(f"{p}: line {reader.line_num}: malformed CSV ({exc})") from None
    return rows
