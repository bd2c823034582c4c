"""Crossover PSO vs classical PSO vs the robust mode vs hand tuning, over 20 swarm seeds.

For each plant (the MSMA actuator and an asymmetric Bouc-Wen plant in the same loop,
:mod:`hystcomp.reproduce.tuning_problem`: identified 2000-operator inverse, 1 µm measurement
noise with common random numbers, by default the paper's 0.02 mm random interference, seed 0)
and each swarm seed 0..S-1, the paper's crossover PSO and the classical PSO run at the paper's
setting (N = 8, 50 iterations, 10,000 samples) from the hand-tuned gains, and
:func:`hystcomp.tuning.robust` (5 restarts of N = 8, 50 iterations over the whole bounds,
log-warped and linear in turn, then a Nelder-Mead polish) runs from the same seed. The final
costs (tracking MSE, mm^2) are summarised by median, min, quartiles and max, with the number of
seeds within 2 % of the best cost any run found on that plant; printed as a table and written to
``OUT/compare_tuners.json`` and ``OUT/compare_tuners.png`` (box plots, hand tuning as a line).

It also prints how smooth the cost is where it matters: the relative spread of the cost over
gains changed by relative amounts up to 7e-12 (:func:`sensitivity`), at the hand-tuned gains and
at the best known ones. Round-off level means a smooth cost; percents mean the closed loop is
chaotic there and "within 2 % of the best known cost" depends on where, to 1e-12, a search
happens to stop.

Run: ``PYTHONPATH=src python examples/compare_tuners.py OUT [--seeds 20] [--disturbance 0.02]
[--plants msma bouc-wen]`` (about 20 minutes on 2 loaded cores for both plants).
"""

from __future__ import annotations

import argparse
import io
import json
import time
from pathlib import Path

import numpy as np

from hystcomp._atomic import atomic_write
from hystcomp.reproduce.tuning_problem import asymmetric_bouc_wen_plant, msma_tuning_problem
from hystcomp.tuning import crossover_pso, evaluate_gains, pso, robust

METHODS = {"crossover-pso": crossover_pso, "pso": pso, "robust": robust}
PLANTS = {"msma": lambda: None, "bouc-wen": asymmetric_bouc_wen_plant}
#: A run "finds the optimum" when its cost is within this fraction of the best known cost.
WITHIN = 0.02


def summary(values: np.ndarray, best: float) -> dict[str, float]:
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(med), "min": float(values.min()), "q1": float(q1),
            "q3": float(q3), "max": float(values.max()),
            "within_2pct": int(np.sum(values <= (1.0 + WITHIN) * best))}


def sensitivity(objective, gains, rel: float = 1e-12, m: int = 8) -> float:
    """``(max - min) / min`` of the cost over ``gains * (1 + k rel)``, ``k = 0..m-1``."""
    rows = np.asarray(gains, dtype=np.float64)[None, :] * (1.0 + rel * np.arange(m))[:, None]
    costs = objective(rows)
    return float((costs.max() - costs.min()) / costs.min())


def compare(plant_name: str, seeds: int, disturbance: float) -> dict:
    prob = msma_tuning_problem(disturbance_amplitude=disturbance or None,
                               plant=PLANTS[plant_name]())
    hand = evaluate_gains(prob.objective, prob.hand_gains)
    finals: dict[str, list[float]] = {name: [] for name in METHODS}
    gains: dict[str, list[list[float]]] = {name: [] for name in METHODS}
    t0 = time.perf_counter()
    for seed in range(seeds):
        for name, method in METHODS.items():
            res = method(prob.objective, prob.hand_gains, prob.bounds, seed=seed)
            finals[name].append(float(res.fun))
            gains[name].append([float(v) for v in res.x])
    elapsed = time.perf_counter() - t0
    best = min(min(v) for v in finals.values())
    table = {"hand-tuned": summary(np.array([hand]), best)}
    table.update({name: summary(np.array(v), best) for name, v in finals.items()})
    print(f"{plant_name}: hybrid control, {len(prob.reference.values)} samples, interference "
          f"{disturbance} mm, N = 8, 50 iterations, {seeds} seeds ({elapsed:.0f} s); best "
          f"known cost {best:.4e} mm^2")
    print(f"{'method':14s} {'median':>10s} {'min':>10s} {'q1':>10s} {'q3':>10s} {'max':>10s}"
          f" {'<=2%':>5s}   [MSE, mm^2]")
    for name, row in table.items():
        print(f"{name:14s} " + " ".join(f"{row[k]:10.4e}" for k in
                                        ("median", "min", "q1", "q3", "max"))
              + f" {row['within_2pct']:5d}")
    cx, cl = np.array(finals["crossover-pso"]), np.array(finals["pso"])
    print(f"crossover-pso lower than pso on {int(np.sum(cx < cl))} of {seeds} seeds")
    name, seed = min(((n, k) for n in finals for k in range(seeds)),
                     key=lambda nk: finals[nk[0]][nk[1]])
    spread = {"hand-tuned": sensitivity(prob.objective, prob.hand_gains),
              "best known": sensitivity(prob.objective, gains[name][seed])}
    where = np.array2string(np.array(gains[name][seed]), precision=4)
    print("cost spread over relative gain changes up to 7e-12: "
          + ", ".join(f"{k} {v * 100:.2g} %" for k, v in spread.items())
          + f" (best known: {name}, seed {seed}, gains {where})")
    return {"samples": len(prob.reference.values), "hand_gains": list(prob.hand_gains),
            "hand_cost": hand, "best_known": best, "summary": table, "final_costs": finals,
            "best_gains": gains, "elapsed_s": elapsed, "spread_1e-12": spread}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="output folder")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--disturbance", type=float, default=0.02,
                        help="interference amplitude in mm (0 for none)")
    parser.add_argument("--plants", nargs="+", choices=tuple(PLANTS), default=list(PLANTS))
    args = parser.parse_args()
    doc = {"disturbance_amplitude": args.disturbance, "particles": 8, "iterations": 50,
           "seeds": args.seeds, "within": WITHIN,
           "plants": {name: compare(name, args.seeds, args.disturbance) for name in args.plants}}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "compare_tuners.json", json.dumps(doc, indent=1) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(args.plants), figsize=(5.5 * len(args.plants), 4.0),
                             squeeze=False)
    for ax, (name, res) in zip(axes[0], doc["plants"].items()):
        ax.boxplot([res["final_costs"][m] for m in METHODS], tick_labels=list(METHODS))
        ax.axhline(res["hand_cost"], color="C3", linestyle="--",
                   label=f"hand tuned {res['hand_cost']:.3e}")
        ax.axhline((1 + WITHIN) * res["best_known"], color="C2", linestyle=":",
                   label="best known + 2 %")
        ax.set_ylabel("final tracking MSE [mm$^2$]")
        ax.set_title(f"{name}, {args.seeds} seeds")
        ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    atomic_write(args.out / "compare_tuners.png", buf.getvalue())
    print(f"wrote compare_tuners.json and compare_tuners.png to {args.out}")


if __name__ == "__main__":
    main()
