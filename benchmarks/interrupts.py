"""Interrupt trials: SIGINT (or SIGTERM) at random moments of ``hystcomp reproduce --quick``.

Each trial starts the command in a fresh empty folder, sends the signal after a delay drawn
uniformly from [0, T] (T = the wall time of one uninterrupted run, measured first), and records
the exit status, the time from the signal to the exit, the stderr lines and what was left in
the folder. Moments are drawn in [0, 0.9 T] by default; run times vary with the machine's load,
so a run that had finished before its signal is reported apart, the span shrinks to 0.9 times
that moment, and trials continue until ``--trials`` runs were interrupted. A trial passes when the command exits non-zero within 5 s, prints at most one line
and no traceback, and leaves the folder empty.

    PYTHONPATH=src python benchmarks/interrupts.py --trials 20 --seed 1
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"
COMMAND = [sys.executable, "-m", "hystcomp", "reproduce", "--quick", "--out", "res"]


def _spawn(cwd: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(SRC))
    return subprocess.Popen(COMMAND, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)


def full_run_seconds() -> float:
    """Wall time of one uninterrupted run (it must succeed)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = _spawn(Path(tmp))
        _, err = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"the uninterrupted run failed ({proc.returncode}): {err.decode()}")
        return time.perf_counter() - t0


def trial(delay: float, sig: int) -> dict:
    """One interrupted run; returns its record."""
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        proc = _spawn(cwd)
        time.sleep(delay)
        late = proc.poll() is not None
        proc.send_signal(sig)
        t0 = time.perf_counter()
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        waited = time.perf_counter() - t0
        left = sorted(str(p.relative_to(cwd)) for p in cwd.rglob("*"))
    text = err.decode(errors="replace").strip()
    ok = (proc.returncode != 0 and waited < 5.0 and len(text.splitlines()) <= 1
          and "Traceback" not in text and not left)
    return {"delay": delay, "status": proc.returncode, "waited": waited, "stderr": text,
            "left": left, "ok": ok, "late": late}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--signal", choices=("SIGINT", "SIGTERM"), default="SIGINT")
    ap.add_argument("--span", type=float, default=0.9,
                    help="signal moments are drawn in [0, span * T]")
    args = ap.parse_args()
    sig = signal.Signals[args.signal]
    span = full_run_seconds()
    print(f"uninterrupted run: {span:.1f} s; {args.trials} trials of {args.signal} at uniform "
          f"random moments in [0, {args.span * span:.1f}] s at most (seed {args.seed})")
    rng = np.random.default_rng(args.seed)
    limit, results = args.span * span, []
    while sum(not r["late"] for r in results) < args.trials:
        results.append(trial(float(rng.uniform(0.0, limit)), sig))
        if results[-1]["late"]:  # runs got faster: draw the next moments in a shorter span
            limit = min(limit, args.span * results[-1]["delay"])
    for r in results:
        verdict = "finished before the signal" if r["late"] else "ok" if r["ok"] else "FAIL"
        print(f"  at {r['delay']:5.2f} s: exit {r['status']:4d} after {r['waited']:.2f} s, "
              f"left {len(r['left'])} files, {verdict}: {r['stderr'][:90]}")
    valid = [r for r in results if not r["late"]]
    passed = sum(r["ok"] for r in valid)
    print(f"{passed}/{len(valid)} interrupted trials passed ({len(results) - len(valid)} runs "
          f"had finished before their signal); slowest exit "
          f"{max(r['waited'] for r in valid):.2f} s after the signal")
    return 0 if passed == len(valid) else 1


if __name__ == "__main__":
    sys.exit(main())
