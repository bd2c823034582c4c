"""Controller kernels are read from numba's on-disk cache by a second process; the closed-loop
kernels that take the plant's step function are (necessarily) compiled per process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from hystcomp._kernels import control as kc

CACHED = ("pid_step", "feedforward_step", "hybrid_step", "_diverged", "mean_squared_error_run")
PER_PROCESS = ("closed_loop_run", "batch_mse_run", "batch_signals_run")

_SCRIPT = """
import json
import numpy as np
from hystcomp._kernels import control as kc
from hystcomp.control import PID, HybridController, InverseFeedforward
from hystcomp.models import StopPIModel
h = HybridController(StopPIModel(1.0, [0.0, 0.1], [0.1, 0.1]), PID(0.3, 200.0, 0.0, 1e-4),
                     u_min=0.0, u_max=0.7)
h.step(0.1, 0.0)
PID(1.0, 1.0, 0.0, 1e-3).step(0.1, 0.0)
InverseFeedforward(StopPIModel(1.0, [0.0], [0.1])).step(0.1)
kc._diverged(0.0, 0.0, 1.0)
kc.mean_squared_error_run(np.ones(3), np.zeros(3), 0)
print(json.dumps({n: [sum(getattr(kc, n).stats.cache_hits.values()),
                      sum(getattr(kc, n).stats.cache_misses.values())] for n in %r}))
""" % (CACHED,)


def test_cache_flags():
    for name in CACHED:
        assert getattr(kc, name)._cache.__class__.__name__ == "FunctionCache", name
    for name in PER_PROCESS:
        assert getattr(kc, name)._cache.__class__.__name__ == "NullCache", name


def test_second_process_loads_controller_kernels_from_cache():
    env = dict(os.environ, PYTHONPATH=str(Path(kc.__file__).parents[2]))
    runs = [json.loads(subprocess.run([sys.executable, "-c", _SCRIPT], env=env, check=True,
                                      capture_output=True, text=True).stdout)
            for _ in range(2)]
    for name, (hits, misses) in runs[1].items():
        assert misses == 0 and hits >= 1, (name, hits, misses)
