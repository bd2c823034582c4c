"""The ``hystcomp`` command line: a thin layer over the library.

Each subcommand lives in its own module and is registered in :mod:`hystcomp.cli.main`.
User errors (bad arguments, bad files, bad configuration) exit with status 2 and a one-line
message, without a traceback.
"""

from .main import main

__all__ = ["main"]
