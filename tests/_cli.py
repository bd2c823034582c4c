"""Helpers for CLI tests."""

from __future__ import annotations


def error_line(capsys) -> str:
    """The captured stderr, asserted to be exactly one line (the CLI's user-error contract)."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err
