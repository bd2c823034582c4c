"""Benchmark of the PID tuners on the MSMA hybrid-control problem at the paper's setting.

N = 8 particles, 50 iterations, a 10,000-sample closed loop (1 s at Ts = 1e-4 s), the MSMA
actuator with an identified 2000-operator inverse and the 0.02 mm random interference
(:mod:`hystcomp.reproduce.tuning_problem`). It prints the machine and sizes, then

1. the time of one crossover-PSO and one classical-PSO search with the batched compiled
   objective (:func:`hystcomp.tuning.closed_loop_objective`), after compilation, median of
   ``--repeat`` runs;
2. the same search driven by a pyswarms-style objective that loops over particles in Python
   and runs each one with ``simulate(..., engine="python")`` (the controller's and plant's
   streaming ``step``). One such run costs seconds, so a whole search (408-~600 runs) would
   take many minutes: we time ``--python-evals`` particle evaluations, check they give the
   same costs as the batched objective, and extrapolate to the search's ``nfev``;
3. the ratio;
4. the search's wall time per particle-sample (``time / (nfev * N)``, the rows run in
   ``os.cpu_count()`` threads) against the plant's own ``simulate`` time per sample, and the
   same search through an objective that calls ``simulate_batch`` on every evaluation
   (re-checking the inputs and recomputing the feedforward each time) as the baseline.

Run: ``PYTHONPATH=src python benchmarks/tuning.py [--repeat 3] [--python-evals 4]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from hystcomp.simulate import simulate, simulate_batch
from hystcomp.tuning import crossover_pso, pso
from hystcomp.reproduce.tuning_problem import msma_tuning_problem


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--python-evals", type=int, default=4)
    args = parser.parse_args()
    print(f"machine: {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
          f"python {platform.python_version()} numpy {np.__version__}")
    t0 = time.perf_counter()
    prob = msma_tuning_problem(disturbance_amplitude=0.02)
    n = len(prob.reference.values)
    print(f"problem: MSMA hybrid control, {n} samples, inverse with "
          f"{prob.inverse_model.thresholds.size} stop operators, 0.02 mm interference "
          f"(setup incl. identification and compilation {time.perf_counter() - t0:.1f} s)")
    print("setting: N = 8 particles, 50 iterations")

    results = {}
    for name, method in (("crossover-pso", crossover_pso), ("pso", pso)):
        method(prob.objective, prob.hand_gains, prob.bounds, max_iter=1, seed=0)  # warm-up
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            res = method(prob.objective, prob.hand_gains, prob.bounds, seed=0)
            times.append(time.perf_counter() - t)
        results[name] = (statistics.median(times), res)
        print(f"{name:14s} batched compiled: {statistics.median(times):6.2f} s (median of "
              f"{args.repeat}), nfev = {res.nfev}, best MSE {res.fun:.4e} mm^2 at "
              f"{np.array2string(res.x, precision=4)}")

    # cost per particle-sample against the plant alone, and against re-preparing per evaluation
    n_eval = results["crossover-pso"][1].nfev
    u = np.full(n, 0.3)
    t_plant = statistics.median(_timed(lambda: prob.plant.simulate(u)) for _ in range(5)) / n

    def unprepared(positions):
        prob.plant.rng.bit_generator.state = prob.objective.noise_state
        res = simulate_batch(prob.plant, prob.template, prob.reference, positions,
                             prob.disturbance)
        return np.where(res.diverged, np.inf, res.mse)

    t_old = statistics.median(_timed(lambda: crossover_pso(unprepared, prob.hand_gains,
                                                           prob.bounds, seed=0))
                              for _ in range(args.repeat))
    t_new = results["crossover-pso"][0]
    per = t_new / (n_eval * n)
    print(f"plant simulate alone: {t_plant * 1e6:.3f} us per sample; crossover-pso search "
          f"{per * 1e6:.3f} us per particle-sample ({per / t_plant:.2f}x the plant, "
          f"{os.cpu_count()} threads)")
    print(f"crossover-pso with simulate_batch per evaluation (baseline): {t_old:6.2f} s; "
          f"prepared objective {t_new:6.2f} s ({t_old / t_new:.1f}x faster)")

    # per-particle Python simulation on a few gain sets of the last swarm
    gains = results["crossover-pso"][1].positions[:args.python_evals]
    t = time.perf_counter()
    slow = []
    for row in gains:
        prob.plant.rng.bit_generator.state = prob.objective.noise_state
        res = simulate(prob.plant, prob.template.with_gains(*row), prob.reference,
                       prob.disturbance, engine="python")
        slow.append(res.metrics["mse"])
    per_eval = (time.perf_counter() - t) / gains.shape[0]
    fast = prob.objective(gains)
    print(f"per-particle Python simulate(engine='python'): {per_eval:.2f} s per particle "
          f"evaluation ({gains.shape[0]} measured); costs equal the batched ones to "
          f"{np.max(np.abs(np.array(slow) - fast)):.1e} mm^2")
    for name, (t_fast, res) in results.items():
        t_slow = per_eval * res.nfev
        print(f"{name:14s} per-particle Python (extrapolated to nfev = {res.nfev}): "
              f"{t_slow:7.0f} s; ratio {t_slow / t_fast:6.0f}x")


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
