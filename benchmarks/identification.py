"""Benchmark: the paper's 2000-stop-operator inverse PI on 20,000 samples.

Run: ``PYTHONPATH=src python benchmarks/identification.py [--repeats 3]``

Prints the machine, the sizes, the median of several runs of
* the batch fit (regressors + weighted prior-augmented solve) for both solvers, next to the
  estimated cost of a textbook numpy RLS over the same samples, and
* one streaming update at n = 2002 (compiled fused kernel) next to a textbook numpy update,
  both measured in this run.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from hystcomp import PIModel
from hystcomp.identification import RWLS, BoundedLS, fit_inverse_pi, threshold_grid


class _BVLS(BoundedLS):
    """The previous BoundedLS solver: scipy's BVLS on the reduced system (R, z)."""

    def fit(self, Phi, y, weights=None):
        from scipy.optimize import lsq_linear

        R, z = self._reduce(Phi, y, weights)
        lo = np.zeros(R.shape[0])
        lo[list(self.free)] = -np.inf
        self.params_ = lsq_linear(R, z, bounds=(lo, np.inf), method="bvls").x
        return self


def _data(n_samples: int):
    t = np.arange(n_samples) / 2000.0
    u = 60.0 * (1 + np.exp(-0.25 * t) * np.sin(2 * np.pi * 1.0 * t - np.pi / 2))  # one-sided
    plant = PIModel(0.25, threshold_grid(u, 30), 0.4 * np.exp(-np.arange(30) / 8.0) / 3,
                    input_unit="V", output_unit="um")
    return u, plant(u)


def _median(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _numpy_rls_step(P, theta, phi, y, lam=1.0, alpha=1.0):
    g = P @ phi
    L = g / (lam / alpha + phi @ g)
    theta += L * (y - phi @ theta)
    return (P - np.outer(L, g)) / lam


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--operators", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--updates", type=int, default=100)
    args = ap.parse_args()
    print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    n = args.operators + 2
    print(f"inverse PI: {args.operators} stop operators (+ linear + offset = {n} parameters), "
          f"{args.samples} samples; median of {args.repeats} runs")
    u, y = _data(args.samples)
    fit_inverse_pi(u[:200], y[:200], n_operators=10)  # compile kernels

    results = {}
    for solver in ("seminormal", "qr"):
        sec, res = _median(lambda: fit_inverse_pi(u, y, n_operators=args.operators,
                                                  solver=solver), args.repeats)
        results[solver] = res
        print(f"batch fit ({solver:>10}): {sec:8.3f} s   fit NRMSE "
              f"{res.metrics['nrmse_percent']:.4f} % of the u range")
    diff = np.max(np.abs(results["qr"].model(y) - results["seminormal"].model(y)))
    print(f"  qr vs seminormal fitted outputs: max diff {diff / np.ptp(u):.2e} of the u range")

    # monotone (non-negative weights): the active-set BoundedLS against scipy's BVLS on the
    # same regression (the previous solver), interleaved in this run
    bvls = _BVLS(lower=0.0, free=(-1,), solver="seminormal")
    for name, est in (("active set", BoundedLS(lower=0.0, free=(-1,), solver="seminormal")),
                      ("scipy bvls (baseline)", bvls)):
        sec, res = _median(lambda: fit_inverse_pi(u, y, n_operators=args.operators,
                                                  estimator=est), args.repeats)
        results[name] = res
        print(f"monotone fit ({name:>21}): {sec:8.3f} s   fit NRMSE "
              f"{res.metrics['nrmse_percent']:.4f} %, {np.sum(res.model.weights == 0)} "
              "weights at 0")
    diff = np.max(np.abs(results["active set"].model(y)
                         - results["scipy bvls (baseline)"].model(y)))
    print(f"  active set vs bvls fitted outputs: max diff {diff / np.ptp(u):.2e} of the u range")

    rng = np.random.default_rng(0)
    Phi = rng.standard_normal((args.updates + 1, n))
    ys = rng.standard_normal(args.updates + 1)
    est = RWLS(n)
    est.update(Phi[0], ys[0])  # compile + allocate

    def stream():
        for k in range(1, args.updates + 1):
            est.update(Phi[k], ys[k])

    sec_fast, _ = _median(stream, args.repeats)
    P, theta = np.eye(n) * 1e4, np.zeros(n)
    n_np = max(10, args.updates // 4)

    def numpy_stream():
        nonlocal P
        for k in range(1, n_np + 1):
            P = _numpy_rls_step(P, theta, Phi[k], ys[k])

    sec_np, _ = _median(numpy_stream, args.repeats)
    ms_fast, ms_np = 1e3 * sec_fast / args.updates, 1e3 * sec_np / n_np
    print(f"streaming update n={n}: compiled {ms_fast:.2f} ms, textbook numpy {ms_np:.2f} ms "
          f"(x{ms_np / ms_fast:.1f})")
    print(f"textbook numpy RLS over all {args.samples} samples (estimated from the per-update "
          f"time): {ms_np * args.samples / 1e3:.0f} s")


if __name__ == "__main__":
    main()
