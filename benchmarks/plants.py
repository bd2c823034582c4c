"""Samples per second of the MSMA actuator's compiled batch simulation.

Usage::

    PYTHONPATH=src python benchmarks/plants.py [N_SAMPLES]

Compares, in the same run, the compiled ``MSMAActuator().simulate`` (default plant: coil lag,
KP hysteresis, mechanics, sensor noise) and the static hysteresis alone against a pure-Python
per-step loop over the same KP recursion (numpy vectorised over the hysterons).
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np

from hystcomp.plants import MSMAActuator


def median_time(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def python_loop(kp, u):
    """Per-step Python baseline of the KP recursion (numpy over the hysterons)."""
    a = kp.ramp_width
    xi = np.zeros(kp.n_hysterons)
    y = np.empty(u.size)
    for k, uk in enumerate(u):
        lo = np.clip((uk - kp.alpha) / a, 0.0, 1.0)
        hi = np.clip((uk - kp.beta + a) / a, 0.0, 1.0)
        xi = np.maximum(lo, np.minimum(hi, xi))
        y[k] = kp.weights @ xi
    return y


def main(n: int = 1_000_000) -> None:
    plant = MSMAActuator(seed=0)
    static = MSMAActuator(coil_time_constant=None, natural_frequency=None, noise_rms=0.0)
    t = plant.sample_time * np.arange(n)
    u = 0.35 - 0.35 * np.exp(-t / (t[-1] + 1.0)) * np.cos(2 * np.pi * 5.0 * t)
    plant.simulate(u[:10])
    static.hysteresis.simulate(u[:10])  # compile
    t_full = median_time(lambda: plant.simulate(u))
    t_kp = median_time(lambda: static.hysteresis.simulate(u))
    n_py = 5_000
    t_py = median_time(lambda: python_loop(static.hysteresis, u[:n_py]), repeats=3) / n_py * n
    print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    print(f"MSMAActuator default: {static.hysteresis.n_hysterons} hysterons, {n} samples, "
          f"median of 5 runs (Python baseline: {n_py} samples, median of 3, scaled)")
    rows = [("compiled simulate, default plant (lag+KP+mechanics+noise)", t_full),
            ("compiled simulate, static KP hysteresis", t_kp),
            ("pure-Python per-step loop (numpy over hysterons), KP", t_py)]
    for name, tt in rows:
        print(f"  {name:58s} {n / tt / 1e6:8.3f} M samples/s  ({t_py / tt:7.1f}x baseline)")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
