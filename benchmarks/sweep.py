"""Benchmark of hystcomp.sweep: the same study serially and on a 2-worker LocalCluster.

The study (``--tasks`` swarm runs on the MSMA hybrid-control problem: 500-operator identified
inverse, ``--samples``-sample loop, N = 8, ``--iterations`` iterations, methods alternating
crossover PSO / classical PSO, 0.02 mm interference) runs

1. serially in this process (``workers=0``), the baseline. The tuning objective already
   spreads each swarm evaluation over ``os.cpu_count()`` threads, so this baseline uses both
   cores part of the time; for reference the same serial run is also timed pinned to one
   core (``os.sched_setaffinity``, Linux);
2. on a 2-worker LocalCluster (one thread per worker), timed from the moment the cluster is
   up (start-up reported separately), into a fresh output folder.

Before the timed part, this process runs a two-task sweep of the same problem with zero
iterations (imports of the table and plot code, numba's cache, the identification of the
inverse, which each process caches) and every worker runs one such task (``Client.run``), so
none of that is timed on either side; the tables must be identical (checked). The speed-up
is serial time / cluster time measured in the same run. On a machine whose cores are shared with other work the
speed-up drops below the core count; the script prints the load average beside it.

Run: ``PYTHONPATH=src python benchmarks/sweep.py [--tasks 8] [--samples 5000] [--iterations 10]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from _common import machine

from hystcomp.studies import Study, run_task, sweep


def _study(tasks: int, samples: int, iterations: int) -> Study:
    return Study.from_dict({
        "study": {"name": "bench", "seed": 5, "replicates": tasks // 2},
        "grid": {"method": ["crossover-pso", "pso"], "n_operators": [500]},
        "setup": {"samples": samples, "iterations": iterations, "disturbance": 0.02}})


def _timed(study: Study, out: Path, **kwargs) -> tuple[float, list]:
    t0 = time.perf_counter()
    res = sweep(study, out, progress=False, **kwargs)
    return time.perf_counter() - t0, res.rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--samples", type=int, default=5000)
    parser.add_argument("--iterations", type=int, default=10)
    args = parser.parse_args()
    from dask.distributed import Client, LocalCluster

    print(f"machine: {machine()}")
    study = _study(args.tasks, args.samples, args.iterations)
    warm = dict(study.tasks()[0], iterations=0)  # the same problem, identified once
    print(f"study: {len(study.tasks())} tasks, {args.samples} samples, N = 8, "
          f"{args.iterations} iterations, 500-operator inverse")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sweep(_study(2, args.samples, 0), tmp / "warm", workers=0, progress=False)
        serial, rows_serial = _timed(study, tmp / "serial", workers=0)
        cores = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(cores)})
        try:
            pinned, rows_pinned = _timed(study, tmp / "pinned", workers=0)
        finally:
            os.sched_setaffinity(0, cores)  # before the cluster: workers inherit it
        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster:
            startup = time.perf_counter() - t0
            with Client(cluster) as client:
                client.run(run_task, warm)
            parallel, rows_dask = _timed(study, tmp / "dask", scheduler=cluster.scheduler_address)
    assert rows_serial == rows_dask == rows_pinned, "serial and cluster tables differ"
    load = os.getloadavg()
    print(f"serial (this process)        {serial:7.2f} s")
    print(f"serial, pinned to one core   {pinned:7.2f} s")
    print(f"2-worker LocalCluster        {parallel:7.2f} s   (+ {startup:.1f} s cluster "
          "start-up, not included)")
    print(f"speed-up                     {serial / parallel:7.2f}x  (tables identical; load "
          f"average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on {os.cpu_count()} cores)")
    print(f"speed-up vs one-core serial  {pinned / parallel:7.2f}x")


if __name__ == "__main__":
    main()
