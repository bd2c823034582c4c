"""Time of ``hystcomp reproduce``, cold and warm, stage by stage.

Each run is a fresh Python process that imports hystcomp, runs the study
(:func:`hystcomp.reproduce.run_study`: the paper chain of identification, open loop, both
tunings and hybrid control, then the extra sections families, compensators and drift)
and writes every output (:func:`hystcomp.reproduce.write_outputs`: figures, results.json,
report.md, inverse.json) into a temporary folder, as ``hystcomp reproduce --out DIR`` does.

* cold: numba's cache in an empty temporary folder (``NUMBA_CACHE_DIR``), so every cached
  kernel compiles, as on a fresh clone; target <= 40 s on 2 cores;
* warm: a second process on the same cache; target <= 20 s on 2 cores.

Printed per run: the wall time of the process (interpreter start-up and imports included),
its CPU time (all threads, ``time.process_time`` at the end: unlike wall time it does not grow
with the load of a shared machine; on 2 idle cores the wall time is at most the CPU time), and
per stage the wall time as ``report.md``'s timings table records it (``Study.timings``) and
the CPU time (between the pipeline's progress calls), plus the imports and the writing of the
outputs.

Run: ``PYTHONPATH=src python benchmarks/reproduce.py [--warm-runs 1]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGETS = {"cold": 40.0, "warm": 20.0}


def child() -> None:
    """One reproduction in this process; prints its timings as one JSON line."""
    t_start = time.perf_counter()
    from hystcomp.reproduce import load_config, run_study, write_outputs

    stages = {"imports": time.perf_counter() - t_start}
    marks = [time.process_time()]  # CPU time at the start of each stage
    cpu = {"imports": marks[0]}
    study = run_study(load_config(), lambda stage: marks.append(time.process_time()))
    marks.append(time.process_time())
    stages.update(study.timings)
    cpu.update({name: b - a for name, a, b in zip(study.timings, marks[1:], marks[2:])})
    t0, c0 = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory() as out:
        write_outputs(study, Path(out) / "results")
    stages["write_outputs"] = time.perf_counter() - t0
    cpu["write_outputs"] = time.process_time() - c0
    res = {name: sim.metrics["error_rate_percent"] for name, sim in study.simulations.items()}
    print(json.dumps({"stages": stages, "stages_cpu": cpu, "cpu": time.process_time(),
                      "error_rate_percent": res}))


def _run(cache_dir: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, __file__, "--child"], env=env, check=True,
                          capture_output=True, text=True)
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    doc["wall"] = time.perf_counter() - t0
    return doc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warm-runs", type=int, default=1)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child()
        return
    print(f"machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}; "
          f"load average {os.getloadavg()[0]:.1f} at start")
    with tempfile.TemporaryDirectory() as cache:
        runs = [("cold", _run(cache))]
        runs += [("warm", _run(cache)) for _ in range(args.warm_runs)]
    names = list(runs[0][1]["stages"])
    print(f"{'stage [s]':22s}" + "".join(f"{label + ' wall':>11s}{label + ' CPU':>11s}"
                                         for label, _ in runs))
    for name in names:
        print(f"{name:22s}" + "".join(f"{doc['stages'][name]:11.2f}{doc['stages_cpu'][name]:11.2f}"
                                      for _, doc in runs))
    for label, doc in runs:
        print(f"{label}: {doc['wall']:.1f} s wall, {doc['cpu']:.1f} s CPU "
              f"(target <= {TARGETS[label]:.0f} s on 2 cores)")
    rates = {tuple(sorted(doc["error_rate_percent"].items())) for _, doc in runs}
    print("error rates [%] equal in every run:" if len(rates) == 1 else
          "error rates [%] DIFFER between runs:",
          ", ".join(f"{k} {v:.2f}" for k, v in runs[0][1]["error_rate_percent"].items()))


if __name__ == "__main__":
    main()
