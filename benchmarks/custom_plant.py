"""A plant of your own: a compiled kernel (``CompiledPlant``) against the same plant in Python.

The plant is the README's backlash + first-order lag. Both versions run the same closed loop
(a PID, 20,000 samples at Ts = 1 ms) through :func:`hystcomp.simulate` and the same tuning
objective (8 particles per evaluation, :func:`hystcomp.tuning.closed_loop_objective`); the
script prints µs per sample and per evaluation and the ratio, measured in this run, and checks
that both give the same outputs.

Run: ``PYTHONPATH=src python benchmarks/custom_plant.py``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from _common import machine, median_time
from hystcomp import PID, CompiledPlant, simulate
from hystcomp.contract import Kernel
from hystcomp.tuning import closed_loop_objective

TS, N = 1e-3, 20_000


@nb.njit
def backlash_lag_step(u, params, state):
    a, b = params
    state[0] = max(u - b, min(u + b, state[0]))
    state[1] = a * state[1] + (1.0 - a) * state[0]
    return state[1]


class CompiledBacklashLag(CompiledPlant):
    def __init__(self, time_constant=5e-3, backlash=0.05):
        self.a, self.b = np.exp(-TS / time_constant), backlash
        super().__init__(sample_time=TS)

    def kernel(self):
        return Kernel(backlash_lag_step, (self.a, self.b), np.zeros(2))


class PythonBacklashLag:
    sample_time = TS

    def __init__(self, time_constant=5e-3, backlash=0.05):
        self.a, self.b = np.exp(-TS / time_constant), backlash
        self.reset()

    def reset(self):
        self.z = self.x = 0.0

    def step(self, u):
        self.z = max(u - self.b, min(u + self.b, self.z))
        self.x = self.a * self.x + (1.0 - self.a) * self.z
        return self.x


def main() -> None:
    print(f"machine: {machine()}")
    ref = 0.5 + 0.4 * np.sin(2 * np.pi * np.arange(N) * TS)
    pid = PID(0.5, 60.0, 0.0, TS)
    fast, slow = CompiledBacklashLag(), PythonBacklashLag()
    y_fast = simulate(fast, pid, ref).y
    y_slow = simulate(slow, pid, ref).y
    t_fast = median_time(lambda: simulate(fast, pid, ref), 5) / N
    t_slow = median_time(lambda: simulate(slow, pid, ref), 3) / N
    gains = np.column_stack([np.linspace(0.1, 1.0, 8), np.linspace(20, 100, 8), np.zeros(8)])
    f_fast = closed_loop_objective(fast, pid, ref)
    f_slow = closed_loop_objective(slow, pid, ref)
    e_fast = median_time(lambda: f_fast(gains), 5)
    e_slow = median_time(lambda: f_slow(gains), 1, warmup=0)
    print(f"closed loop with a PID, {N} samples (outputs equal to "
          f"{np.max(np.abs(y_fast - y_slow)):.1e}):")
    print(f"  CompiledPlant (numba kernel)   {t_fast * 1e6:8.3f} µs/sample")
    print(f"  Python plant (reset/step)      {t_slow * 1e6:8.3f} µs/sample  "
          f"-> compiled {t_slow / t_fast:.0f}x faster")
    print(f"tuning objective, 8 particles x {N} samples: compiled {e_fast * 1e3:.1f} ms, "
          f"Python {e_slow * 1e3:.0f} ms per evaluation ({e_slow / e_fast:.0f}x)")


if __name__ == "__main__":
    main()
