"""Atomic writes leave either the old or the new content, never a partial file or folder."""

from __future__ import annotations

import pytest

from hystcomp._atomic import atomic_directory, atomic_write, atomic_write_with


def test_atomic_write_replaces_and_failure_keeps_old(tmp_path):
    target = tmp_path / "sub" / "model.json"
    atomic_write(target, "old")
    assert target.read_text() == "old"

    def broken(fh):
        fh.write(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write_with(target, broken)
    assert target.read_text() == "old"
    assert sorted(p.name for p in target.parent.iterdir()) == ["model.json"]


def test_atomic_directory(tmp_path):
    out = tmp_path / "results"
    with atomic_directory(out) as d:
        (d / "a.txt").write_text("1")
    assert (out / "a.txt").read_text() == "1"
    with pytest.raises(KeyboardInterrupt):
        with atomic_directory(out) as d:
            (d / "b.txt").write_text("2")
            raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]
    with atomic_directory(out) as d:
        (d / "c.txt").write_text("3")
    assert sorted(p.name for p in out.iterdir()) == ["c.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]
