"""Benchmark of the PID tuners at the paper's setting (N = 8, 50 iterations, 10,000 samples).

Skeleton on a synthetic linear problem until the batched MSMA closed loop lands: a discrete PID
(positional form, THEORY.md section 5) around the first-order plant
y(k+1) = a y(k) + b u(k - D) (a dead time of D samples, so that high gains destabilise the loop
and the optimum is interior) tracking a 1 Hz sine, cost = tracking MSE, inf when the loop diverges.

It prints the machine and sizes, then

1. the time of one tuning run with the objective vectorised over the swarm (the closed-loop
   error filter e = R (1 - z^-1)(1 - a z^-1) / den(z) evaluated with scipy.signal.lfilter), next
   to the same search driven by a pyswarms-style per-particle, per-sample Python simulation,
   median of several runs each, and the ratio;
2. the final cost over many seeds of crossover PSO, classical PSO and the hand-tuned gains
   (median and spread), the comparison the MSMA version will report.

Run: ``PYTHONPATH=src python benchmarks/tuning.py [--repeat 3] [--seeds 20]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from scipy.signal import lfilter

from hystcomp.tuning import crossover_pso, evaluate_gains, pso

A, B, TS = 0.95, 0.05, 1e-3           # plant pole, input gain (unit DC gain), sample time [s]
DELAY = 5                             # dead time D [samples]
N_SAMPLES = 10_000
REFERENCE = np.sin(2 * np.pi * 1.0 * TS * np.arange(N_SAMPLES))
HAND_GAINS = np.array([1.0, 5.0, 0.001])                     # Kp, Ki, Kd
BOUNDS = [(0.0, 20.0), (0.0, 200.0), (0.0, 0.05)]


def mse_vectorised(gains: np.ndarray) -> np.ndarray:
    """Tracking MSE of each row [Kp, Ki, Kd] from the closed-loop error transfer function."""
    ng = np.r_[np.zeros(1 + DELAY), B]                          # b z^-(1+D)
    dc_dg = np.convolve([1.0, -1.0], [1.0, -A])                 # (1 - z^-1)(1 - a z^-1)
    dc_dg = np.r_[dc_dg, np.zeros(DELAY + 1)]
    costs = np.empty(gains.shape[0])
    with np.errstate(all="ignore"):
        for m, (kp, ki, kd) in enumerate(gains):
            nc = np.array([kp + ki * TS + kd / TS, -kp - 2 * kd / TS, kd / TS])
            den = dc_dg + np.convolve(nc, ng)                    # Dc Dg + Nc Ng
            if np.any(np.abs(np.roots(den)) >= 1.0):
                costs[m] = np.inf
                continue
            e = lfilter(dc_dg, den, REFERENCE)
            costs[m] = np.mean(e * e)
    return costs


def mse_per_particle(gains: np.ndarray) -> np.ndarray:
    """The same cost by a per-particle, per-sample Python loop (the pyswarms-style baseline)."""
    costs = np.empty(gains.shape[0])
    for m, (kp, ki, kd) in enumerate(gains):
        y = integral = e_prev = acc = 0.0
        u_past = [0.0] * DELAY                                  # u(k-D), ..., u(k-1)
        for r in REFERENCE:
            e = r - y
            integral += TS * e
            u = kp * e + ki * integral + kd * (e - e_prev) / TS
            e_prev = e
            acc += e * e
            u_past.append(u)
            y = A * y + B * u_past.pop(0)
            if abs(y) > 1e12:
                acc = np.inf
                break
        costs[m] = acc / N_SAMPLES
    return costs


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    print(f"machine: {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
          f"python {platform.python_version()} numpy {np.__version__}")
    print(f"setting: N = 8 particles, 50 iterations, {N_SAMPLES} samples per closed loop")

    probe = np.array([HAND_GAINS, [5.0, 50.0, 0.01], [20.0, 200.0, 0.05]])
    fast, slow = mse_vectorised(probe), mse_per_particle(probe)
    finite = np.isfinite(slow)
    same_inf = bool(np.array_equal(np.isinf(fast), np.isinf(slow)))
    print(f"check: finite costs agree to "
          f"{np.max(np.abs(fast[finite] - slow[finite]) / slow[finite]):.1e} (relative), "
          f"diverging gains agree: {same_inf}; costs {fast}")

    for name, method in (("crossover-pso", crossover_pso), ("pso", pso)):
        t_fast, r_fast = timed(lambda: method(mse_vectorised, HAND_GAINS, BOUNDS, seed=0),
                               args.repeat)
        t_slow, r_slow = timed(lambda: method(mse_per_particle, HAND_GAINS, BOUNDS, seed=0),
                               args.repeat)
        print(f"{name:14s} nfev = {r_fast.nfev:4d}: swarm-vectorised {t_fast:7.3f} s, per-particle "
              f"Python {t_slow:7.3f} s (median of {args.repeat}), ratio {t_slow / t_fast:5.1f}x; "
              f"best cost {r_fast.fun:.3e} / {r_slow.fun:.3e} at gains {np.round(r_fast.x, 4)}")

    hand = evaluate_gains(mse_vectorised, HAND_GAINS)
    print(f"final cost over {args.seeds} seeds (hand-tuned gains: {hand:.4e}):")
    for name, method in (("crossover-pso", crossover_pso), ("pso", pso)):
        finals = np.array([method(mse_vectorised, HAND_GAINS, BOUNDS, seed=s).fun
                           for s in range(args.seeds)])
        q1, med, q3 = np.percentile(finals, [25, 50, 75])
        print(f"  {name:14s} median {med:.4e}  IQR [{q1:.4e}, {q3:.4e}]  "
              f"min {finals.min():.4e}  max {finals.max():.4e}")


if __name__ == "__main__":
    main()
