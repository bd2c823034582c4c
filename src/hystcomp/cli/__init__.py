"""The ``hystcomp`` command line: a thin layer over the library.

Each subcommand lives in its own module and is registered in :mod:`hystcomp.cli.main`.
User errors (bad arguments, bad files, bad configuration) exit with status 2 and a one-line
message, without a traceback. SIGINT and SIGTERM abort cleanly with exit status 130 and 143
(:mod:`hystcomp._interrupt`); a signal that arrives while the command's modules are imported is
recorded and honoured when :func:`main` starts.
"""

import _signal  # the C module, already loaded: a handler is in place before any import

_early: list[int] = []


def _record_early(signum, frame) -> None:
    _early.append(signum)


_previous = {s: _signal.signal(s, _record_early) for s in (_signal.SIGINT, _signal.SIGTERM)}
try:
    from .. import _interrupt

    with _interrupt.handlers(defer=True):
        from .main import main
finally:
    for _s, _h in _previous.items():
        _signal.signal(_s, _h)
if _early:
    _interrupt.record(_early[0])

__all__ = ["main"]
