"""Inverse-based against inversion-free compensation on equal terms (issue 18, THEORY.md 12).

Run ``PYTHONPATH=src python examples/compare_compensators.py [--quick] [--out DIR]``.

Per plant, one identification record (decaying one-sided loops,
:func:`hystcomp.experiments.hysteresis_excitation`, slow enough that the plant's dynamics
open no loop of their own) serves every method:

* **paper**: the paper's stop-operator inverse (2000 operators; ``--quick``: 200) fitted by
  RWLS to the record (:func:`hystcomp.experiments.identify_inverse`);
* **inverse**: the best forward family of :func:`~hystcomp.identification.select_model` on the
  record (free-run validation on its last 30 %), compensated by its exact inverse
  (:class:`~hystcomp.control.InverseFeedforward` from the model's ``inverse_state()``);
* **inversion-free**: the same selected model as internal model of
  :class:`~hystcomp.control.InversionFreeFeedforward` (4 sub-steps per sample).

Each runs open loop and as hybrid ``sat(ff + PI)`` (:class:`~hystcomp.control.HybridController`),
with and without an output interference (the paper's 0.02 mm on the MSMA's 0.9 mm reference;
the same fraction of the reference range elsewhere). Tuning budget, the same for every method:
one classical PSO (:func:`~hystcomp.tuning.pso`, 8 particles x 10 iterations, ``--quick``
4 x 4, seed 7) of ``(kp, ki)`` on the undisturbed hybrid; the inversion-free gain ``K`` gets one
more such swarm on its open loop, bounded by the step-size limit (the inverse-based methods
have nothing to tune there). The figure of merit is the paper's error rate
(:func:`hystcomp.metrics.error_rate_percent`, max |e| over the reference range) against the
measured output. The onset columns
split the undisturbed hybrid's error rate into the window where the reference is in the lowest
10 % of its range (the MSMA's onset, where the slope vanishes and the inversion-free lag
``e ~ dr/dt / (K s)`` peaks) and the rest; the hybrid's error rate is the larger of the two.

Plants: the default :class:`~hystcomp.plants.MSMAActuator`; an asymmetric Bouc-Wen plant;
a Preisach plant behind second-order mechanics (:class:`~hystcomp.plants.HammersteinPlant`).
The models only see plant input/output records.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hystcomp.control import PID, HybridController, InverseFeedforward, InversionFreeFeedforward
from hystcomp.datasets import Dataset
from hystcomp.experiments import hysteresis_excitation, identify_inverse, record
from hystcomp.identification.selection import select_model
from hystcomp.metrics import error_rate_percent
from hystcomp.plants import BoucWenPlant, HammersteinPlant, MSMAActuator, PreisachPlant
from hystcomp.plants.dynamics import LinearDynamics
from hystcomp.plants.hysteresis import triangular_grid
from hystcomp.signals import one_sided_sinusoid, random_interference
from hystcomp.simulate import simulate
from hystcomp.tuning import closed_loop_objective, pso

METHODS = ("paper", "inverse", "inversion_free")
SUBSTEPS = 4
#: The paper's interference amplitude relative to its reference range (0.02 mm of 0.9 mm).
INTERFERENCE_FRACTION = 0.02 / 0.9


@dataclass
class Case:
    """A plant (fresh copies with the same noise seed), its sample time and its reference."""

    name: str
    make: object
    sample_time: float
    reference: np.ndarray
    lag_time: float
    pi_bounds: tuple
    kp_levels: int
    start: int = 0


def _msma(quick: bool) -> Case:
    ts = 1e-4
    ref = one_sided_sinusoid(0.45, 1.0, ts, 1.0, offset=0.45).values[:10_000]
    return Case("msma", lambda: MSMAActuator(sample_time=ts, seed=11), ts, ref,
                1e-3 + 2 * 0.7 / (2 * np.pi * 400.0), ((0.0, 2.0), (0.0, 2000.0)), 36)


def _bouc_wen(quick: bool) -> Case:
    ts = 1e-3

    def make():
        return BoucWenPlant(d=1.0, alpha=0.6, beta=1.0, gamma=0.6, n=1.0, substeps=4,
                            input_range=(0.0, 2.0), noise_rms=2e-3, seed=12, sample_time=ts)

    # Bouc-Wen has no rest state: after a loop over the input range the output at u = 0 stays
    # at y_lo > 0 (the virgin curve from h = 0 is never revisited). The reference keeps inside
    # [y_lo, y_hi] of the cycled loop with 10 % margins, every controller first tracks one
    # period from rest and the figures are taken over the second period (start = 1000).
    sweep = make().simulate(np.concatenate((np.linspace(0.0, 2.0, 2000),
                                            np.linspace(2.0, 0.0, 2000))))
    y_hi, y_lo = float(sweep.max()), float(sweep[-1])
    span = y_hi - y_lo
    ref = one_sided_sinusoid(0.4 * span, 1.0, ts, 2.0, offset=y_lo + 0.5 * span).values
    return Case("bouc_wen", make, ts, ref, 0.0, ((0.0, 4.0), (0.0, 400.0)), 24, start=1000)


def _preisach_dynamics(quick: bool) -> Case:
    ts = 1e-4
    a, b = triangular_grid((0.0, 1.0), 30)
    # asymmetric density: switching fields spread along the diagonal, wider loops high up
    w = np.exp(-((a - b) - 0.15 - 0.2 * a) ** 2 / 0.02) * (0.3 + a)
    w /= w.sum()

    def make():
        static = PreisachPlant(a, b, w, (0.0, 1.0), linear=0.1)
        return HammersteinPlant(static, LinearDynamics.second_order(150.0, 0.6, ts),
                                noise_rms=1e-3, seed=13, sample_time=ts)

    # from the plant's rest output y = 0 (all relays down at u = 0) up to 0.8 of its 1.1 reach
    ref = one_sided_sinusoid(0.4, 1.0, ts, 1.0, offset=0.4).values
    return Case("preisach_dynamics", make, ts, ref, 2 * 0.6 / (2 * np.pi * 150.0),
                ((0.0, 2.0), (0.0, 2000.0)), 24)


def _identify(case: Case, quick: bool):
    """The shared record, the paper's inverse and the selected forward model."""
    plant = case.make()
    lo, hi = plant.input_range
    lag = max(case.lag_time, 5 * case.sample_time)
    ex = hysteresis_excitation((lo, hi), case.sample_time, lag_time=lag,
                               loop_error=2e-3 if quick else 1e-3, loops=8 if quick else 12)
    data = record(plant, ex)
    step = max(1, data.u.size // (15_000 if quick else 40_000))
    shared = Dataset(data.t[::step], data.u[::step], data.y[::step],
                     input_unit=data.input_unit, output_unit=data.output_unit)
    paper = identify_inverse(shared, n_operators=200 if quick else 2000,
                             solver="seminormal").model
    sel = select_model(shared.u, shared.y, candidates=("kp",) if quick else ("mpi", "gpi", "kp"),
                       options={"kp": {"n_levels": case.kp_levels}})
    return shared, paper, sel


def _pso(objective, bounds, quick: bool):
    n, it = (4, 4) if quick else (8, 10)
    x0 = [0.5 * (lo + hi) for lo, hi in bounds]
    return pso(objective, x0, bounds, n_particles=n, max_iter=it, seed=7)


def _feedforwards(case: Case, paper, model, quick: bool) -> dict:
    plant = case.make()
    lo, hi = plant.input_range
    ifree = InversionFreeFeedforward(model, 1.0, sample_time=case.sample_time,
                                     input_range=(lo, hi), substeps=SUBSTEPS)
    f = closed_loop_objective(case.make(), ifree, case.reference, start=case.start)
    tuned = _pso(f, [(0.0, ifree.gain_limit)], quick)
    return {"paper": InverseFeedforward(paper),
            "inverse": InverseFeedforward(model.inverse(), initial_state=model.inverse_state()),
            "inversion_free": ifree.with_gain(float(tuned.x[0]))}


def _hybrid(ff, gains, case: Case, lo: float, hi: float) -> HybridController:
    return HybridController(ff, PID(gains[0], gains[1], 0.0, case.sample_time, u_min=lo,
                                    u_max=hi))


def _tune_pi(ff, case: Case, lo: float, hi: float, quick: bool):
    """(kp, ki) by one PSO of the undisturbed hybrid's tracking MSE (kd = 0)."""
    f = closed_loop_objective(case.make(), _hybrid(ff, (0.0, 0.0), case, lo, hi),
                              case.reference, start=case.start)

    def pi_only(positions):
        return f(np.column_stack((positions, np.zeros(len(positions)))))

    return _pso(pi_only, case.pi_bounds, quick).x


def _onset_split(e: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """The error rate ``100 max|e| / range(r)`` over the samples where r is in the lowest 10 %
    of its range (the onset window), and over the others: the larger is the error rate."""
    low = r <= r.min() + 0.1 * np.ptp(r)
    rate = 100.0 * np.abs(e) / np.ptp(r)
    return float(rate[low].max()), float(rate[~low].max())


def study(case: Case, quick: bool) -> dict:
    """The table of one plant: error rates of every method and structure, and the signals."""
    t0 = time.perf_counter()
    _, paper, sel = _identify(case, quick)
    model = sel.model
    lo, hi = case.make().input_range
    ffs = _feedforwards(case, paper, model, quick)
    r = case.reference
    d = random_interference(INTERFERENCE_FRACTION * np.ptp(r), case.sample_time,
                            r.size * case.sample_time, hold_time=0.01, seed=3)
    d = d.values[:r.size]
    rows, signals = {}, {}
    for name in METHODS:
        gains = _tune_pi(ffs[name], case, lo, hi, quick)
        row = {"pi_gains": [float(g) for g in gains]}
        for label, ctl in (("open_loop", ffs[name]),
                           ("hybrid", _hybrid(ffs[name], gains, case, lo, hi))):
            for dist_label, dist in (("", None), ("_disturbed", d)):
                res = simulate(case.make(), ctl, r, dist, start=case.start)
                row[label + dist_label] = error_rate_percent(res.e, r, case.start)
                if not dist_label:
                    signals[(name, label)] = res.e
        row["hybrid_onset"], row["hybrid_elsewhere"] = _onset_split(
            signals[(name, "hybrid")][case.start:], r[case.start:])
        rows[name] = row
    ifree = ffs["inversion_free"]
    return {"plant": case.name, "model": sel.best, "rows": rows,
            "inversion_free_gain": ifree.gain, "gain_limit": ifree.gain_limit,
            "model_max_slope": ifree.slope, "seconds": time.perf_counter() - t0,
            "signals": signals, "t": np.arange(r.size) * case.sample_time, "reference": r}


COLUMNS = ("open_loop", "open_loop_disturbed", "hybrid", "hybrid_disturbed",
           "hybrid_onset", "hybrid_elsewhere")


def table(result: dict) -> str:
    """The plant's table as text (error rates in %)."""
    head = (f"{result['plant']}: selected model {result['model']}, inversion-free K = "
            f"{result['inversion_free_gain']:.4g} (limit {result['gain_limit']:.4g}, "
            f"s_max {result['model_max_slope']:.4g}, {SUBSTEPS} sub-steps)")
    lines = [head, f"{'method':<16}" + "".join(f"{c:>22}" for c in COLUMNS) + "   PI gains"]
    for name, row in result["rows"].items():
        cells = "".join(f"{row[c]:>22.4f}" for c in COLUMNS)
        lines.append(f"{name:<16}{cells}   kp {row['pi_gains'][0]:.4g}, ki "
                     f"{row['pi_gains'][1]:.4g}")
    return "\n".join(lines)


def figure(result: dict, path: Path) -> None:
    """Tracking error of every method, open loop (top) and hybrid (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    t, r = result["t"], result["reference"]
    axes[0].plot(t, r, "k")
    axes[0].set_ylabel("reference")
    for ax, label in zip(axes[1:], ("open_loop", "hybrid")):
        for name in METHODS:
            rate = result["rows"][name][label]
            ax.plot(t, result["signals"][(name, label)], lw=0.8, label=f"{name} ({rate:.3f} %)")
        ax.set_ylabel(f"error, {label.replace('_', ' ')}")
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{result['plant']}: inverse-based vs inversion-free")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


CASES = {"msma": _msma, "bouc_wen": _bouc_wen, "preisach_dynamics": _preisach_dynamics}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced settings (the tests')")
    ap.add_argument("--plants", nargs="+", choices=tuple(CASES), default=tuple(CASES))
    ap.add_argument("--out", type=Path, help="write one PNG per plant and results.json here")
    args = ap.parse_args(argv)
    results = []
    for name in args.plants:
        res = study(CASES[name](args.quick), args.quick)
        print(table(res))
        print(f"  ({res['seconds']:.1f} s)")
        results.append(res)
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            figure(res, args.out / f"compare_{name}.png")
    if args.out:
        keep = [{k: v for k, v in res.items() if k not in ("signals", "t", "reference")}
                for res in results]
        (args.out / "results.json").write_text(json.dumps(keep, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
