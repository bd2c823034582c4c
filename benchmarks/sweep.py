"""Benchmark of hystcomp.sweep: the same study serially and on a 2-worker LocalCluster.

The study (``--tasks`` swarm runs on the MSMA hybrid-control problem: 500-operator identified
inverse, ``--samples``-sample loop, N = 8, ``--iterations`` iterations, methods alternating
crossover PSO / classical PSO, 0.02 mm interference) runs

1. serially in this process (``workers=0``), the baseline;
2. on a 2-worker LocalCluster (one thread per worker), timed from the moment the cluster is
   up (start-up reported separately), into a fresh output folder.

Both runs start with a warm-up sweep of one task on the same executor, so numba's cache
loading and each worker's identification of the inverse are outside the timed part on both
sides, and both tables must be identical (checked). The speed-up is serial time / cluster
time measured in the same run. On a machine whose cores are shared with other work the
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

from hystcomp.sweep import Study, sweep


def _study(tasks: int, samples: int, iterations: int) -> Study:
    return Study.from_dict({
        "study": {"name": "bench", "seed": 5, "replicates": tasks // 2},
        "grid": {"method": ["crossover-pso", "pso"], "n_operators": [500]},
        "setup": {"samples": samples, "iterations": iterations, "disturbance": 0.02}})


def _timed(study: Study, warm: Study, out: Path, **kwargs) -> tuple[float, list]:
    sweep(warm, out / "warm", progress=False, **kwargs)
    t0 = time.perf_counter()
    res = sweep(study, out / "run", progress=False, **kwargs)
    return time.perf_counter() - t0, res.rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--samples", type=int, default=5000)
    parser.add_argument("--iterations", type=int, default=10)
    args = parser.parse_args()
    from dask.distributed import LocalCluster

    print(f"machine: {machine()}")
    study = _study(args.tasks, args.samples, args.iterations)
    # one replicate of each method: every worker identifies the (shared) inverse once
    warm = _study(2, args.samples, 0)
    print(f"study: {len(study.tasks())} tasks, {args.samples} samples, N = 8, "
          f"{args.iterations} iterations, 500-operator inverse")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        serial, rows_serial = _timed(study, warm, tmp / "serial", workers=0)
        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster:
            startup = time.perf_counter() - t0
            parallel, rows_dask = _timed(study, warm, tmp / "dask",
                                         scheduler=cluster.scheduler_address)
    assert rows_serial == rows_dask, "serial and cluster tables differ"
    load = os.getloadavg()
    print(f"serial (this process)        {serial:7.2f} s")
    print(f"2-worker LocalCluster        {parallel:7.2f} s   (+ {startup:.1f} s cluster "
          "start-up, not included)")
    print(f"speed-up                     {serial / parallel:7.2f}x  (tables identical; load "
          f"average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
