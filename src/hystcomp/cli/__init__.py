"""The ``hystcomp`` command line: a thin layer over the library.

Each subcommand lives in its own module and is registered in :mod:`hystcomp.cli.main`.
User errors (bad arguments, bad files, bad configuration) exit with status 2 and a one-line
message, without a traceback. SIGINT and SIGTERM abort cleanly with exit status 130 and 143
(:mod:`hystcomp._interrupt`); a signal that arrives while the command's modules are imported is
recorded and honoured when :func:`main` starts.
"""

from .. import _interrupt

with _interrupt.handlers(defer=True):
    from .main import main

__all__ = ["main"]
