"""SIGINT / SIGTERM handling of the command line: a clean abort, never an ignored signal.

:func:`handlers` installs one handler for both signals. It records the first signal and raises
:class:`Interrupted` (a ``KeyboardInterrupt``, so ``finally`` and ``except BaseException``
clean-ups run) in the main thread. Inside :func:`deferred` (moving finished outputs into place,
removing temporary files) a signal is only recorded; :func:`raise_if_pending` raises it at the
next safe point. An interrupt that Python could not propagate (raised in a ctypes callback or a
finaliser, and printed as "Exception ignored") is raised again at once (:func:`_rearm`); and
because the record survives, a signal whose exception some code swallowed is still honoured:
output sets check it before they are moved in, progress callbacks check it, and the CLI checks
it at exit.

Without :func:`handlers` (library use) nothing is installed: :func:`deferred` and
:func:`raise_if_pending` still work with Python's default ``KeyboardInterrupt``.
"""

from __future__ import annotations

import _thread
import contextlib
import functools
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "handlers", "deferred", "raise_if_pending", "pending", "clear"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state = {"signum": None, "deferring": 0}
_installed = {"count": 0}  # handlers() blocks active: only then does a signal raise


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
def deferred(*, raise_after: bool = True) -> Iterator[None]:
    """Record signals without raising while the block runs (short, must-finish sections).

    With ``raise_after`` a signal recorded meanwhile is raised when the outermost deferred
    block ends normally; without, it waits for the next :func:`raise_if_pending`.
    """
    _state["deferring"] += 1
    try:
        yield
    finally:
        _state["deferring"] -= 1
    if raise_after and not _state["deferring"] and _installed["count"]:
        raise_if_pending()


def _rearm(unraisable, previous_hook) -> None:
    """``sys.unraisablehook``: an :class:`Interrupted` raised where Python cannot propagate it
    (a ctypes callback such as numba's object-code cache, a ``__del__``) is not printed;
    the signal is raised again in the main thread, at its next bytecode."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt) and _state["signum"] is not None:
        _thread.interrupt_main(_state["signum"])
        return
    previous_hook(unraisable)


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
    previous_hook = sys.unraisablehook
    sys.unraisablehook = functools.partial(_rearm, previous_hook=previous_hook)
    _installed["count"] += 1
    try:
        if defer:
            with deferred(raise_after=False):
                yield
        else:
            yield
    finally:
        _installed["count"] -= 1
        sys.unraisablehook = previous_hook
        for s, h in previous.items():
            signal.signal(s, h)
