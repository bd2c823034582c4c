"""Safe text reading (hystcomp._textio) and size guards (hystcomp._limits): every limit from
both sides, positions counted by hand, the memory estimates against their formulas."""

from __future__ import annotations

import csv
import os

import pytest

from hystcomp._limits import (check_memory, fit_bytes, format_bytes, memory_limit, signal_bytes,
                              text_bytes)
from hystcomp._textio import (MAX_DEPTH, MAX_NUMBER_CHARS, read_csv_rows, read_json, read_text,
                              read_toml)
from hystcomp.errors import ConfigError, DataFileError, SizeLimitError


@pytest.mark.parametrize("text, expected", [
    ("2G", 2 * 1024**3), ("500M", 500 * 1024**2), ("1.5 GiB", 1.5 * 1024**3), ("64k", 65536),
    ("1e9", 1e9), ("12345", 12345), ("3T", 3 * 1024**4),
])
def test_memory_limit_from_the_environment(monkeypatch, text, expected):
    monkeypatch.setenv("HYSTCOMP_MEMORY_LIMIT", text)
    assert memory_limit() == expected


@pytest.mark.parametrize("text", ["abc", "0", "-1G", "2X", "G"])
def test_bad_memory_limit_is_refused_naming_the_variable(monkeypatch, text):
    monkeypatch.setenv("HYSTCOMP_MEMORY_LIMIT", text)
    with pytest.raises(ConfigError, match="HYSTCOMP_MEMORY_LIMIT must be a positive size"):
        memory_limit()


def test_default_limit_is_80_percent_of_physical_memory(monkeypatch):
    monkeypatch.delenv("HYSTCOMP_MEMORY_LIMIT", raising=False)
    physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert memory_limit() == pytest.approx(0.8 * physical)


def test_check_memory_at_the_limit_and_above(monkeypatch):
    monkeypatch.setenv("HYSTCOMP_MEMORY_LIMIT", "1M")
    check_memory(1024**2, "exactly the limit")
    with pytest.raises(SizeLimitError, match=r"^one byte more needs about 1 MiB of memory, over "
                                             r"the limit of 1 MiB \(set HYSTCOMP_MEMORY_LIMIT"):
        check_memory(1024**2 + 1, "one byte more")
    for bad in (float("nan"), float("inf")):
        with pytest.raises(SizeLimitError):
            check_memory(bad, "not a number")


def test_estimates_by_hand():
    # n = 3 operators + 2 unknowns = 5: 8 * (3 * 10 * 5 + 4 * 25) bytes
    assert fit_bytes(10, 3) == 8 * (150 + 100)
    # 24 signals of one run; a batch of 8 runs adds 2 signals for each of the 7 extra runs
    assert signal_bytes(1000) == 8 * 1000 * 24
    assert signal_bytes(1000, 8) == 8 * 1000 * (24 + 14)
    assert text_bytes(100) == 1000
    assert format_bytes(512) == "512 B" and format_bytes(1536) == "1.5 KiB"
    assert format_bytes(3 * 1024**3) == "3 GiB"


def _nested(depth: int, opener: str, closer: str, inner: str = "1") -> str:
    return opener * depth + inner + closer * depth


@pytest.mark.parametrize("reader, wrap, levels", [
    (read_json, lambda body: '{"a": ' + body + "}", 1),  # the object is one level
    (read_toml, lambda body: "a = " + body + "\n", 0),
])
def test_nesting_limit_from_both_sides(tmp_path, reader, wrap, levels):
    path = tmp_path / "f"
    path.write_text(wrap(_nested(MAX_DEPTH - levels, "[", "]")))
    assert reader(path, "test file") is not None
    path.write_text(wrap(_nested(MAX_DEPTH - levels + 1, "[", "]")))
    with pytest.raises(DataFileError, match=f"nested deeper than {MAX_DEPTH} levels"):
        reader(path, "test file")


def test_deep_json_error_names_the_column(tmp_path):
    path = tmp_path / "m.json"
    path.write_text("[" * 100_000)
    with pytest.raises(DataFileError, match=f"m.json: line 1, column {MAX_DEPTH + 1}: JSON "
                                            f"nested deeper"):
        read_json(path, "model file")


def test_brackets_inside_strings_do_not_count(tmp_path):
    path = tmp_path / "s.json"
    path.write_text('{"a": "' + "[" * 1000 + '"}')
    assert read_json(path, "test file") == {"a": "[" * 1000}


def test_number_length_limit_from_both_sides(tmp_path):
    path = tmp_path / "n.json"
    path.write_text('{"x": ' + "7" * MAX_NUMBER_CHARS + "}")
    assert read_json(path, "test file")["x"] == int("7" * MAX_NUMBER_CHARS)
    path.write_text('{"x": 1,\n "y": ' + "7" * (MAX_NUMBER_CHARS + 1) + "}")
    with pytest.raises(DataFileError, match=r"n.json: line 2, column 7: number literal of 101 "
                                            r"characters \(at most 100\)"):
        read_json(path, "test file")


@pytest.mark.parametrize("content, reader, message", [
    (b'{"x": 1, "y": NaN}', read_json, r"line 1, column 15: NaN is not a JSON number"),
    (b'{"x": 1, "y": Infinity}', read_json, r"line 1, column 15: Infinity is not a JSON number"),
    (b'{"x": 1,\n"y": -Infinity}', read_json, r"line 2, column 6: -Infinity is not a JSON"),
    # line 3: the byte after "2,caf" (5 characters) is column 6
    (b"t,u\n0,1\n2,caf\xe9\n", read_text, r"line 3, column 6: not a text \(UTF-8\) file: "
                                         r"byte 0xe9"),
    (b"ab\ncd\x00", read_text, r"line 2, column 3: not a text \(UTF-8\) file: NUL"),
])
def test_errors_name_the_line_and_column(tmp_path, content, reader, message):
    path = tmp_path / "f.txt"
    path.write_bytes(content)
    with pytest.raises(DataFileError, match=r"f.txt: " + message):
        reader(path, "test file")


def test_a_byte_order_mark_is_dropped(tmp_path):
    path = tmp_path / "d.csv"
    path.write_bytes(b"\xef\xbb\xbft,u\n")
    assert read_text(path, "data file") == "t,u\n"


def test_csv_field_limit_from_both_sides(tmp_path):
    limit = csv.field_size_limit()
    path = tmp_path / "d.csv"
    path.write_text("t,u\n1," + "9" * limit + "\n")
    assert len(read_csv_rows(path)[1][1][1]) == limit
    path.write_text("t,u\n0,1\n1," + "9" * (limit + 1) + "\n")
    with pytest.raises(DataFileError, match=r"d.csv: line 3: malformed CSV \(field larger than "
                                            r"field limit"):
        read_csv_rows(path)


def test_csv_line_numbers_count_physical_lines(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text('a,"two\nlines"\n1,2\n')
    assert read_csv_rows(path) == [(2, ["a", "two\nlines"]), (3, ["1", "2"])]


def test_toml_errors_use_the_callers_class(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("x = \n")
    with pytest.raises(ConfigError, match=r"c.toml: invalid TOML: .*\(at line 1, column 5\)"):
        read_toml(path, "config file", ConfigError)
    path.write_text("x = " + "9" * 5000 + "\n")
    with pytest.raises(ConfigError, match="c.toml: invalid TOML"):
        read_toml(path, "config file", ConfigError)


def test_file_over_the_memory_limit_is_refused_before_reading(tmp_path, monkeypatch):
    monkeypatch.setenv("HYSTCOMP_MEMORY_LIMIT", "1K")
    path = tmp_path / "big.json"
    path.write_text("[" + "1," * 60 + "1]")  # 123 bytes: 1230 > 1024
    with pytest.raises(SizeLimitError, match="reading the model file .*big.json"):
        read_json(path, "model file")
    path.write_text("[1]")
    assert read_json(path, "model file") == [1]


def test_missing_and_folder_paths(tmp_path):
    with pytest.raises(DataFileError, match="cannot read the model file"):
        read_json(tmp_path / "none.json", "model file")
    with pytest.raises(DataFileError, match="not a file"):
        read_json(tmp_path, "model file")
