"""Crossover PSO vs classical PSO vs hand tuning on the MSMA hybrid-control tuning problem.

For each swarm seed 0..S-1 both optimisers run at the paper's setting (N = 8, 50 iterations,
10,000 samples) from the hand-tuned gains, on the same problem
(:mod:`hystcomp.reproduce.tuning_problem`: identified 2000-operator inverse, 1 µm measurement noise with common random numbers, and by
default the paper's 0.02 mm random interference, seed 0). The final costs (tracking MSE, mm^2)
are summarised by median, min, quartiles and max, printed as a table and written to
``OUT/compare_tuners.json`` and ``OUT/compare_tuners.png`` (box plot, hand tuning as a line).

Run: ``PYTHONPATH=src python examples/compare_tuners.py OUT [--seeds 20] [--disturbance 0.02]``
(about 3-4 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import io
import json
import time
from pathlib import Path

import numpy as np

from hystcomp._atomic import atomic_write
from hystcomp.tuning import crossover_pso, evaluate_gains, pso
from hystcomp.reproduce.tuning_problem import msma_tuning_problem


def summary(values: np.ndarray) -> dict[str, float]:
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(med), "min": float(values.min()), "q1": float(q1),
            "q3": float(q3), "max": float(values.max())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="output folder")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--disturbance", type=float, default=0.02,
                        help="interference amplitude in mm (0 for none)")
    args = parser.parse_args()
    prob = msma_tuning_problem(disturbance_amplitude=args.disturbance or None)
    hand = evaluate_gains(prob.objective, prob.hand_gains)
    finals: dict[str, list[float]] = {"crossover-pso": [], "pso": []}
    gains: dict[str, list[list[float]]] = {"crossover-pso": [], "pso": []}
    t0 = time.perf_counter()
    for seed in range(args.seeds):
        for name, method in (("crossover-pso", crossover_pso), ("pso", pso)):
            res = method(prob.objective, prob.hand_gains, prob.bounds, seed=seed)
            finals[name].append(float(res.fun))
            gains[name].append([float(v) for v in res.x])
    elapsed = time.perf_counter() - t0
    cx, cl = np.array(finals["crossover-pso"]), np.array(finals["pso"])
    table = {"hand-tuned": summary(np.array([hand])), "crossover-pso": summary(cx),
             "pso": summary(cl)}
    print(f"MSMA hybrid control, {len(prob.reference.values)} samples, interference "
          f"{args.disturbance} mm, N = 8, 50 iterations, {args.seeds} seeds ({elapsed:.0f} s)")
    print(f"{'method':14s} {'median':>10s} {'min':>10s} {'q1':>10s} {'q3':>10s} {'max':>10s}"
          "   [MSE, mm^2]")
    for name, row in table.items():
        print(f"{name:14s} " + " ".join(f"{row[k]:10.4e}" for k in
                                        ("median", "min", "q1", "q3", "max")))
    wins = int(np.sum(cx < cl))
    print(f"crossover-pso lower than pso on {wins} of {args.seeds} seeds; both below the hand "
          f"tuning on {int(np.sum(cx < hand))} / {int(np.sum(cl < hand))} seeds")
    doc = {"samples": len(prob.reference.values), "disturbance_amplitude": args.disturbance,
           "particles": 8, "iterations": 50, "seeds": args.seeds,
           "hand_gains": list(prob.hand_gains), "hand_cost": hand, "summary": table,
           "final_costs": finals, "best_gains": gains, "crossover_wins": wins,
           "elapsed_s": elapsed}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "compare_tuners.json", json.dumps(doc, indent=1) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.boxplot([cx, cl], tick_labels=["crossover PSO", "classical PSO"])
    ax.axhline(hand, color="C3", linestyle="--", label=f"hand tuned {hand:.3e}")
    ax.set_ylabel("final tracking MSE [mm$^2$]")
    ax.set_title(f"MSMA PID tuning, {args.seeds} seeds")
    ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    atomic_write(args.out / "compare_tuners.png", buf.getvalue())
    print(f"wrote compare_tuners.json and compare_tuners.png to {args.out}")


if __name__ == "__main__":
    main()
