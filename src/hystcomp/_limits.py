"""Size guards: estimate the memory a run needs before allocating it, refuse beyond a limit.

The limit is ``HYSTCOMP_MEMORY_LIMIT`` (bytes, or a number with a suffix K, M, G, T: powers of
1024) or, when unset, 80 % of the machine's physical memory. The estimates count the float64
arrays a run holds at its peak (8 bytes a value); they are deliberately simple upper bounds.
"""

from __future__ import annotations

import os
import re

from .errors import ConfigError, SizeLimitError

__all__ = ["ENV_MEMORY_LIMIT", "memory_limit", "check_memory", "format_bytes", "fit_bytes",
           "signal_bytes", "text_bytes"]

ENV_MEMORY_LIMIT = "HYSTCOMP_MEMORY_LIMIT"
_UNITS = {"": 1, "K": 1024, "M": 1024**2, "G": 1024**3, "T": 1024**4}
#: float64 signals of one closed-loop run (time, reference, feedforward, command, output,
#: error, noise, interference, plot copies, ...).
_SIGNALS_PER_RUN = 24


def memory_limit() -> float:
    """The limit in bytes: ``HYSTCOMP_MEMORY_LIMIT`` or 80 % of the physical memory."""
    text = os.environ.get(ENV_MEMORY_LIMIT, "").strip()
    if text:
        m = re.fullmatch(r"([0-9]+(?:\.[0-9]*)?(?:[eE][0-9]+)?)\s*([KMGT]?)i?B?", text,
                         flags=re.IGNORECASE)
        if m is None or float(m.group(1)) <= 0:
            raise ConfigError(f"{ENV_MEMORY_LIMIT} must be a positive size such as 4G or "
                              f"500M; got {text!r}")
        return float(m.group(1)) * _UNITS[m.group(2).upper()]
    try:
        return 0.8 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # no sysconf (Windows)
        return 8.0 * 1024**3


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human figure (KiB, MiB, GiB, ...)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1024
    raise AssertionError("unreachable")


def check_memory(needed: float, what: str) -> None:
    """Raise :class:`~hystcomp.errors.SizeLimitError` if ``needed`` bytes exceed the limit.

    ``what`` describes the run (``"fit_pi with 100000 operators on 500 samples"``); the
    message gives the estimate and the limit.
    """
    limit = memory_limit()
    if not needed <= limit:  # also refuses nan
        raise SizeLimitError(f"{what} needs about {format_bytes(needed)} of memory, over the "
                             f"limit of {format_bytes(limit)} (set {ENV_MEMORY_LIMIT} to "
                             f"change it)")


def fit_bytes(rows: float, operators: float) -> float:
    """Peak of a least-squares fit with ``n = operators + 2`` unknowns on ``rows`` samples.

    Operator outputs, the regressor matrix and its prior-augmented copy (``3 rows n``) plus the
    ``n x n`` factor, its copies in the bounded solver (``4 n^2``), 8 bytes each.
    """
    n = float(operators) + 2.0
    return 8.0 * (3.0 * float(rows) * n + 4.0 * n * n)


def signal_bytes(samples: float, runs: float = 1.0) -> float:
    """Closed-loop runs of ``samples`` samples: the signals of one run plus two per extra
    batch run (the batch of a swarm keeps its commands and outputs)."""
    return 8.0 * float(samples) * (_SIGNALS_PER_RUN + 2.0 * max(float(runs) - 1.0, 0.0))


def text_bytes(file_bytes: float) -> float:
    """Parsing a text file of ``file_bytes`` bytes: its bytes, the decoded text and the parsed
    rows or numbers (Python objects of about 8 times the text)."""
    return 10.0 * float(file_bytes)
