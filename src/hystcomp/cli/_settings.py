"""Settings shared by the CLI commands."""

from __future__ import annotations

import os

#: Environment variable that selects the reduced ("quick") defaults of every command: fewer
#: operators, swarm iterations and a reduced reproduction (used by the README-runs test).
QUICK_ENV = "HYSTCOMP_QUICK"


def quick() -> bool:
    """Whether ``HYSTCOMP_QUICK`` is set to a non-empty value other than ``0``."""
    return os.environ.get(QUICK_ENV, "") not in ("", "0")
