"""Benchmark: fit time and streaming step time of each model family at typical sizes.

Run: ``PYTHONPATH=src python benchmarks/models.py [--samples 20000] [--repeats 3]``

Data: one-sided decaying loops through the default static MSMA hysteresis (KP simulator, 40
node levels), ``--samples`` samples. Baselines measured in the same run: the classical
monotone PI fit (``fit_pi``, 20 plays) for the fit times, and one streaming step of the
classical PI model (20 plays) for the step times. Reported as seconds and as ratios to the
baseline.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, median_time  # noqa: E402

from hystcomp.identification import fit_pi  # noqa: E402
from hystcomp.identification.families import (fit_generalized_pi, fit_kp,  # noqa: E402
                                               fit_modified_pi, fit_preisach)
from hystcomp.plants import MSMAActuator  # noqa: E402


def _data(n: int):
    t = np.linspace(0.0, 1.0, n)
    u = 0.7 * (1.0 - 0.85 * t) * 0.5 * (1.0 - np.cos(2 * np.pi * 12 * t))
    plant = MSMAActuator(coil_time_constant=None, natural_frequency=None, noise_rms=0.0)
    return u, plant.simulate(u)


def _step_time(model, x, repeats: int, inverse: bool) -> float:
    target = model.inverse() if inverse else model
    state0 = model.inverse_state() if inverse else model.initial_state()
    values = model(x) if inverse else x

    def stream():
        s = state0
        for v in values:
            _, s = target.step(float(v), s)

    return median_time(stream, repeats) / values.size


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    u, y = _data(args.samples)
    fits = {
        "pi (20 plays, monotone) [baseline]": lambda: fit_pi(u, y, n_operators=20,
                                                              monotone=True),
        "mpi (16 plays, 2x8 dead zones)": lambda: fit_modified_pi(u, y),
        "gpi (10 plays, equal envelopes)": lambda: fit_generalized_pi(u, y),
        "kp (24 levels, 300 ramps)": lambda: fit_kp(u, y, n_levels=24),
        "preisach (24 levels, 300 relays)": lambda: fit_preisach(u, y, n_levels=24),
    }
    models, base = {}, None
    print(f"fit on {args.samples} samples (median of {args.repeats}):")
    for name, fit in fits.items():
        seconds = median_time(lambda: models.__setitem__(name, fit().model), args.repeats)
        base = seconds if base is None else base
        print(f"  {name:<36} {seconds:8.3f} s   x{seconds / base:7.1f}")
    x = u[:args.steps]
    print(f"streaming step (model.step, one sample, {args.steps} samples, median of "
          f"{args.repeats}):")
    base = None
    for name, model in models.items():
        for inverse in (False, True):
            per = _step_time(model, x, args.repeats, inverse)
            base = per if base is None else base
            label = f"{name.split(' ')[0]}{' inverse' if inverse else ''}"
            print(f"  {label:<20} {per * 1e6:9.1f} us   x{per / base:7.1f}")


if __name__ == "__main__":
    main()
