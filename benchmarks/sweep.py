"""Benchmark of hystcomp.sweep: one study serially, on a 2-worker LocalCluster, and on two
plain processes, each run a fresh process as a user starts it.

The study is ``--study`` (default ``examples/compare_tuners.toml``, the 20-seed tuner
comparison: 40 swarm tunings and 20 hand-tuned runs on one identified 2000-operator inverse;
``--iterations`` overrides its swarm iterations). Each run is a new Python process, timed
from its start to its exit (imports, numba compilation, identification and the table and plot
included), into a fresh output folder:

1. ``serial``: ``hystcomp.sweep(study, out, workers=0)``, the call of
   ``hystcomp sweep STUDY --serial``: the tasks one after another in this process, each swarm
   evaluation (:func:`hystcomp.simulate_batch`) split over ``os.cpu_count()`` threads;
2. ``serial, 1 thread``: the same with ``HYSTCOMP_NUM_THREADS=1``, i.e. one core, which is
   what one worker does;
3. ``2-worker LocalCluster``: :func:`hystcomp.studies.runner.local_cluster` (2 processes of
   one thread, as ``hystcomp sweep STUDY`` starts) and ``sweep(study, out,
   scheduler=<its address>)``; the cluster start-up is reported separately, the wall time
   includes it;
4. ``two plain processes``: the tasks handed one at a time to a ``multiprocessing`` pool of
   two spawned processes of one thread each (:func:`hystcomp.studies.run_task`, no dask),
   then the table and the plot as a sweep writes them: the ceiling of any 2-process run of
   this study on this machine.

Every process identifies the study's plants and compiles the composed kernels on its first
task (the per-process cost printed from run 4): a serial run pays it once, two workers each
pay it at the same time, so it does not shrink with the workers, and the speed-up of a study
with one shared plant stays below the machine's ratio for independent work. The tables of runs
1-4 must be identical (checked). Speed-ups are wall-time ratios from the same invocation;
"cores" is CPU time (the process and its children) over wall time. On a machine shared with
other work the wall times and speed-ups mean little (Linux's autogroup scheduling caps this
session at its share of the cores): the load average is printed beside every run.

Run: ``PYTHONPATH=src python benchmarks/sweep.py [--study FILE] [--iterations N]``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine

from hystcomp.simulate import THREADS_ENV
from hystcomp.studies import Study, load_study, run_task, sweep
from hystcomp.studies import runner
from hystcomp.studies.runner import local_cluster

_HERE = Path(__file__).resolve()
_RUNS = {"serial": "serial, all threads (--serial)", "single": "serial, 1 thread",
         "cluster": "2-worker LocalCluster", "plain": "two plain processes (no dask)"}


def _child_task(spec: dict) -> tuple[dict, int, float, float]:
    """A pool process's task: (row, pid, wall seconds since the process started, CPU s)."""
    row = run_task(spec)
    return row, os.getpid(), time.perf_counter() - _STARTED[0], time.process_time()


_STARTED = [time.perf_counter()]


def _child_init() -> None:
    _STARTED[0] = time.perf_counter()


def _child(mode: str, study: Study, out: Path) -> dict:
    """Run ``mode`` (a key of ``_RUNS``) in this fresh process; returns what the parent prints."""
    info: dict = {}
    if mode in ("serial", "single"):
        rows = sweep(study, out, workers=0, progress=False).rows
    elif mode == "cluster":
        t0 = time.perf_counter()
        with local_cluster(2) as cluster:
            info["startup"] = time.perf_counter() - t0
            rows = sweep(study, out, scheduler=cluster.scheduler_address, progress=False).rows
    else:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(2, initializer=_child_init) as pool:
            done = list(pool.imap_unordered(_child_task, study.tasks(), chunksize=1))
        rows = sorted((d[0] for d in done), key=lambda r: r["task"])
        out.mkdir(parents=True)  # the table and the plot, as a sweep writes them
        runner._write_table(out, rows)
        runner._plot(out, study, rows)
        first: dict[int, float] = {}
        for _, pid, wall, _ in sorted(done, key=lambda d: d[2]):
            first.setdefault(pid, wall)
        info["first_task"] = sorted(first.values())
        info["processes"] = len(first)
    info["rows"] = rows
    return info


def _run(mode: str, doc: dict, tmp: Path) -> dict:
    """Run ``mode`` in a fresh interpreter; adds wall and CPU seconds and the load average."""
    env = dict(os.environ)
    if mode == "serial":
        env.pop(THREADS_ENV, None)
    else:
        env[THREADS_ENV] = "1"
    spec = tmp / f"{mode}.json"
    spec.write_text(json.dumps(doc))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(_HERE), "--child", mode, str(spec),
                           str(tmp / mode)], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{mode} run failed:\n{proc.stderr}")
    info = json.loads((tmp / mode / "info.json").read_text())
    info["wall"] = wall
    info["cpu"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    info["load"] = os.getloadavg()[0]
    return info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path,
                        default=_HERE.parent.parent / "examples" / "compare_tuners.toml")
    parser.add_argument("--iterations", type=int, default=None,
                        help="override the study's swarm iterations")
    parser.add_argument("--child", nargs=3, metavar=("MODE", "STUDY_JSON", "OUT"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        mode, spec, out = args.child
        study = Study.from_dict(json.loads(Path(spec).read_text()))
        info = _child(mode, study, Path(out))
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "info.json").write_text(json.dumps(info))
        return

    study = load_study(args.study)
    doc = study.to_dict()
    if args.iterations is not None:
        doc["setup"]["iterations"] = args.iterations
        study = Study.from_dict(doc)
    s = study.setup
    print(f"machine: {machine()}")
    print(f"study: {args.study.name}, {len(study.tasks())} tasks, {s['samples']} samples, "
          f"N = {s['particles']}, {s['iterations']} iterations, n_operators "
          f"{study.grid['n_operators']}, methods {study.grid['method']}")
    print(f"{'run (each a fresh process)':34s} {'wall':>8s} {'CPU':>8s} {'cores':>6s}  load")
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("serial", "single", "cluster", "plain"):
            res[mode] = r = _run(mode, doc, Path(tmp))
            extra = (f"  (cluster start-up {r['startup']:.1f} s included)"
                     if mode == "cluster" else "")
            print(f"{_RUNS[mode]:34s} {r['wall']:7.2f}s {r['cpu']:7.2f}s "
                  f"{r['cpu'] / r['wall']:6.2f}  {r['load']:4.1f}{extra}", flush=True)
    rows = [res[m]["rows"] for m in res]
    assert all(r == rows[0] for r in rows), "the runs' tables differ"
    first = res["plain"]["first_task"]
    print(f"tables of the four runs identical ({len(rows[0])} rows)")
    print(f"per process before its first task ended: {first[0]:.1f} s / {first[-1]:.1f} s "
          "(imports, numba compilation, identification; paid once per process)")
    serial, single = res["serial"]["wall"], res["single"]["wall"]
    cluster, plain = res["cluster"]["wall"], res["plain"]["wall"]
    print(f"2-worker cluster vs serial          {serial / cluster:5.2f}x")
    print(f"2-worker cluster vs 1-thread serial {single / cluster:5.2f}x")
    print(f"two plain processes vs 1-thread serial {single / plain:5.2f}x (this study's ceiling "
          f"on 2 processes); cluster / plain processes {cluster / plain:5.2f}")


if __name__ == "__main__":
    main()
