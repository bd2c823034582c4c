"""Samples per second of the MSMA actuator's compiled batch simulation.

Usage::

    PYTHONPATH=src python benchmarks/plants.py [N_SAMPLES]

Compares, in the same run, the compiled ``MSMAActuator().simulate`` (default plant: coil lag,
KP hysteresis, mechanics, sensor noise) and the static hysteresis alone against a pure-Python
per-step loop over the same KP recursion (numpy vectorised over the hysterons); the KP and
Preisach kernels (370 hysterons) against the previous kernels (commit 1f76601: scalar loops,
four fixed partial sums for KP, branches for Preisach; copied below), interleaved in the same
run; a Bouc-Wen plant and a single ``plant.step()`` from Python.

Times are CPU times (``time.process_time``; single-threaded code, so they do not grow with the
machine's load as wall times do). Target: the KP and Preisach kernels >= 4 M samples/s for the
default 370 hysterons.
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numba as nb
import numpy as np

from hystcomp._kernels.plants import saturate, simulate_kernel
from hystcomp.plants import BoucWenPlant, MSMAActuator, PreisachPlant


@nb.njit(inline="always")
def _hysteron(us, alpha_s, beta_s, x_prev):
    return max(min(1.0, max(0.0, us - alpha_s)), min(min(1.0, max(0.0, us - beta_s)), x_prev))


@nb.njit
def previous_kp_step(u, params, state):
    """The KP kernel of 1f76601 (no fastmath, four partial sums)."""
    alpha_s, beta_s, w, inv_a, linear, offset, low, high = params
    u = saturate(u, low, high)
    us = u * inv_a
    a0 = a1 = a2 = a3 = 0.0
    n = w.size
    n4 = n - n % 4
    for i in range(0, n4, 4):
        for j in range(4):
            state[i + j] = _hysteron(us, alpha_s[i + j], beta_s[i + j], state[i + j])
        a0 += w[i] * state[i]
        a1 += w[i + 1] * state[i + 1]
        a2 += w[i + 2] * state[i + 2]
        a3 += w[i + 3] * state[i + 3]
    for i in range(n4, n):
        state[i] = _hysteron(us, alpha_s[i], beta_s[i], state[i])
        a0 += w[i] * state[i]
    return linear * u + ((a0 + a1) + (a2 + a3)) + offset


@nb.njit
def previous_preisach_step(u, params, state):
    """The Preisach kernel of 1f76601 (branches)."""
    alpha, beta, w, linear, offset, low, high = params
    u = saturate(u, low, high)
    acc = 0.0
    for i in range(w.size):
        if u >= alpha[i]:
            state[i] = 1.0
        elif u <= beta[i]:
            state[i] = 0.0
        acc += w[i] * state[i]
    return linear * u + acc + offset


def _kernel_rate(step, kernel, u, repeats=5):
    """Samples/s of ``step`` over ``u`` with ``kernel``'s params and state."""
    y = np.empty(u.size)

    def run():
        simulate_kernel(step, kernel.params, kernel.fresh_state(), u, y)

    run()
    return u.size / median_time(run, repeats), y.copy()


def median_time(fn, repeats: int = 5) -> float:
    """Median CPU time of ``fn()`` in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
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

    kp = static.hysteresis
    pr = PreisachPlant(kp.alpha, kp.beta, kp.weights, kp.input_range)
    print(f"hysteresis kernels, {kp.n_hysterons} hysterons, {n} samples, current vs previous "
          "kernel (interleaved, median of 3):")
    for name, plant, old in (("KP", kp, previous_kp_step), ("Preisach", pr,
                                                            previous_preisach_step)):
        k = plant.kernel()
        rates = {"previous": [], "current": []}
        for _ in range(3):
            r_old, y_old = _kernel_rate(old, k, u, 1)
            r_new, y_new = _kernel_rate(k.step, k, u, 1)
            rates["previous"].append(r_old)
            rates["current"].append(r_new)
        r_old, r_new = np.median(rates["previous"]), np.median(rates["current"])
        print(f"  {name:9s} current {r_new / 1e6:7.2f} M samples/s (target >= 4), previous "
              f"{r_old / 1e6:7.2f} ({r_new / r_old:.1f}x); outputs differ by "
              f"{np.max(np.abs(y_new - y_old)):.1e} (summation order)")
    bw = BoucWenPlant(gamma=0.5, input_range=(-1.0, 1.0))
    bw.simulate(u[:10])
    t_bw = median_time(lambda: bw.simulate(u))
    print(f"  Bouc-Wen (RK4, 4 substeps): {n / t_bw / 1e6:.2f} M samples/s")
    plant.reset()
    plant.step(0.1)
    n_step = 20_000
    t_step = median_time(lambda: [plant.step(0.3) for _ in range(n_step)], 3) / n_step
    print(f"  MSMAActuator().step(u) from Python: {t_step * 1e6:.2f} µs per call")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
