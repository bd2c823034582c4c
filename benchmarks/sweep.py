"""Benchmark of hystcomp.sweep: the same study serially and on a 2-worker LocalCluster.

The study has ``--tasks`` tasks on the MSMA hybrid-control problem (``--operators``-operator
identified inverse, ``--samples``-sample loop, N = 8, ``--iterations`` swarm iterations,
methods alternating crossover PSO / classical PSO, 0.02 mm interference). ``--study``:

``monte-carlo`` (default)
    a Monte Carlo over the plant: every task draws its own temperature factor in [0.85, 1]
    and sensor noise in [0.5, 1.5] um, so it identifies its own inverse, tunes and validates;
``shared-plant``
    every task tunes on the same plant (temperature factor 1, 1 um noise), whose inverse each
    process identifies once, before the timing.

It runs, in this order, into fresh output folders:

1. serially in this process (``workers=0``), as a user runs it: each swarm evaluation
   (:func:`hystcomp.simulate_batch`) is spread over ``os.cpu_count()`` threads, the rest of a
   task (identification, the swarm's own code, the validation run) runs in one thread;
2. the same serial run with one thread (:func:`hystcomp.simulate.set_num_threads`), i.e. one
   core;
3. on a 2-worker LocalCluster as ``sweep`` starts it
   (:func:`hystcomp.studies.runner.local_cluster`: one thread per worker, the workers'
   profiler off; a task on a worker runs its swarm evaluations in that one thread), timed
   from the moment the cluster is up.

Before the timed part this process and every worker run a two-task sweep of another seed
with zero iterations (imports, numba compilation, the table and plot code; for
``shared-plant`` also the identification), and the per-process cache of identified problems
is emptied before each timed run of ``monte-carlo``, so both sides identify every plant. The
tables must be identical (checked). The speed-ups are time ratios from the same run; "cores"
is CPU time (this process, or the workers) over wall time. On a machine shared with other
work the figures are noisy and the speed-up falls; the script prints the load average. With
Linux's autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``) a busy process in
another session caps this one at its share of the cores whatever its thread count: all three
runs then show about the same "cores" and the speed-ups drop to about 1.

Run: ``PYTHONPATH=src python benchmarks/sweep.py [--study monte-carlo] [--tasks 12]
[--samples 5000] [--iterations 10] [--operators 500]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from _common import machine

from hystcomp.simulate import get_num_threads, set_num_threads
from hystcomp.studies import Study, run_task, sweep
from hystcomp.studies import task as task_module
from hystcomp.studies.runner import local_cluster


def _study(kind: str, tasks: int, samples: int, iterations: int, operators: int,
           seed: int) -> Study:
    doc = {"study": {"name": "bench", "seed": seed, "replicates": tasks // 2},
           "grid": {"method": ["crossover-pso", "pso"], "n_operators": [operators]},
           "setup": {"samples": samples, "iterations": iterations, "disturbance": 0.02}}
    if kind == "monte-carlo":
        doc["monte_carlo"] = {"temperature_factor": [0.85, 1.0], "noise_rms": [0.0005, 0.0015]}
    return Study.from_dict(doc)


def _timed(study: Study, out: Path, **kwargs) -> tuple[float, float, list]:
    """(wall s, CPU s of this process, rows) of one sweep."""
    w0, c0 = time.perf_counter(), time.process_time()
    res = sweep(study, out, progress=False, **kwargs)
    return time.perf_counter() - w0, time.process_time() - c0, res.rows


def _process_time() -> float:
    return time.process_time()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", choices=("monte-carlo", "shared-plant"),
                        default="monte-carlo")
    parser.add_argument("--tasks", type=int, default=12)
    parser.add_argument("--samples", type=int, default=5000)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--operators", type=int, default=500)
    args = parser.parse_args()
    from dask.distributed import Client

    print(f"machine: {machine()}")
    study = _study(args.study, args.tasks, args.samples, args.iterations, args.operators, 5)
    warm = _study(args.study, 2, args.samples, 0, args.operators, 6)
    if args.study == "shared-plant":  # the timed problem itself, identified once per process
        warm = _study(args.study, 2, args.samples, 0, args.operators, 5)
    print(f"study: {args.study}, {len(study.tasks())} tasks, {args.samples} samples, N = 8, "
          f"{args.iterations} iterations, {args.operators}-operator inverse")
    fresh = task_module._problem.cache_clear if args.study == "monte-carlo" else lambda: None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sweep(warm, tmp / "warm", workers=0, progress=False)
        threads = get_num_threads()
        fresh()
        serial, serial_cpu, rows_serial = _timed(study, tmp / "serial", workers=0)
        previous = set_num_threads(1)
        try:
            fresh()
            single, single_cpu, rows_single = _timed(study, tmp / "single", workers=0)
        finally:
            set_num_threads(previous)
        t0 = time.perf_counter()
        with local_cluster(2) as cluster:
            startup = time.perf_counter() - t0
            with Client(cluster) as client:
                for address in client.scheduler_info()["workers"]:  # as tasks, like the sweep
                    client.gather([client.submit(run_task, spec, workers=[address], pure=False)
                                   for spec in warm.tasks()])
                c0 = sum(client.run(_process_time).values())
                parallel, _, rows_dask = _timed(study, tmp / "dask",
                                                scheduler=cluster.scheduler_address)
                dask_cpu = sum(client.run(_process_time).values()) - c0
    assert rows_serial == rows_single == rows_dask, "serial and cluster tables differ"
    load = os.getloadavg()
    print(f"serial, {threads} threads (workers=0)    {serial:7.2f} s   "
          f"{serial_cpu / serial:4.2f} cores")
    print(f"serial, 1 thread               {single:7.2f} s   {single_cpu / single:4.2f} cores")
    print(f"2-worker LocalCluster          {parallel:7.2f} s   {dask_cpu / parallel:4.2f} cores"
          f"   (+ {startup:.1f} s cluster start-up, not included)")
    print(f"speed-up vs serial             {serial / parallel:7.2f}x  (tables identical; load "
          f"average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on {os.cpu_count()} cores)")
    print(f"speed-up vs 1-thread serial    {single / parallel:7.2f}x")


if __name__ == "__main__":
    main()
