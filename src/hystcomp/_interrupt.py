"""SIGINT / SIGTERM handling of the command line: a clean abort, never an ignored signal.

:func:`handlers` installs one handler for both signals. It records the first signal and raises
:class:`Interrupted` (a ``KeyboardInterrupt``, so ``finally`` and ``except BaseException``
clean-ups run) in the main thread. Inside :func:`deferred` (moving finished outputs into place,
removing temporary files) a signal is only recorded; :func:`raise_if_pending` raises it at the
next safe point. Because the record survives, a signal whose exception some code swallowed is
still honoured: output sets check it before they are moved in, and the CLI checks it at exit.

Without :func:`handlers` (library use) nothing is installed: :func:`deferred` and
:func:`raise_if_pending` still work with Python's default ``KeyboardInterrupt``.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "handlers", "deferred", "raise_if_pending", "pending", "clear"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state = {"signum": None, "deferring": 0}


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread when SIGINT or SIGTERM arrives; ``exit_status`` is 128 + n."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)
        self.exit_status = 128 + self.signum
        self.name = signal.Signals(self.signum).name


def _handler(signum: int, frame) -> None:
    if _state["signum"] is None:
        _state["signum"] = signum
    if not _state["deferring"]:
        raise Interrupted(_state["signum"])


def pending() -> int | None:
    """The recorded signal number, or None."""
    return _state["signum"]


def clear() -> None:
    """Forget a recorded signal (at the start of a CLI run)."""
    _state["signum"] = None


def raise_if_pending() -> None:
    """Raise :class:`Interrupted` if a signal was recorded."""
    if _state["signum"] is not None:
        raise Interrupted(_state["signum"])


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Record signals without raising while the block runs (short, must-finish sections)."""
    _state["deferring"] += 1
    try:
        yield
    finally:
        _state["deferring"] -= 1


@contextlib.contextmanager
def handlers(*, defer: bool = False) -> Iterator[None]:
    """Install the handler for SIGINT and SIGTERM for the block, then restore the previous ones.

    With ``defer=True`` signals are only recorded during the block (used while the CLI's own
    modules are imported, before anything can catch the exception). A no-op outside the main
    thread, where Python cannot install signal handlers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in _SIGNALS}
    try:
        if defer:
            with deferred():
                yield
        else:
            yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
