"""``hystcomp tune``: tune the hybrid controller's PID gains with a particle swarm."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import click

from ._loop import default_reference, load_loop
from ._settings import QUICK_ENV, quick

_METHODS = ("crossover-pso", "pso")
#: Plants whose gain bounds and hand-tuned start are known (the reproduction's [pid]/[tuning]).
_TUNABLE = ("msma",)
_QUICK_ITERATIONS = 5
_QUICK_OPERATORS = 200


def _json_number(value: float) -> float | None:
    """``value`` as a float, or None (JSON null) when it is inf or nan (diverged / no cost)."""
    v = float(value)
    return v if math.isfinite(v) else None


def _identify_on_the_fly(plant_name: str, n_operators: int, out_dir: Path, seed: int) -> Path:
    """Run ``excite`` + ``identify --model inverse-pi`` in the library and save the model in
    ``out_dir/inverse.json``; returns its path."""
    from ..experiments import identification_excitation, identify_inverse, record
    from ..model_io import save_model
    from ._loop import PLANTS
    from ._progress import working

    click.echo(f"no --model given: identifying an inverse model ({n_operators} stop operators) "
               f"from an excitation run of the {plant_name} plant")
    plant = PLANTS[plant_name].build(1e-4, seed, None, True)
    data = record(plant, identification_excitation(plant.input_range, plant.sample_time))
    with working(f"fitting inverse-pi ({n_operators} operators, {len(data)} samples)"):
        fit = identify_inverse(data, n_operators=n_operators, solver="seminormal")
    provenance = {"data_file": None, "experiment": data.source, "role": "inverse",
                  "output_range": [float(data.y.min()), float(data.y.max())],
                  "fit_settings": fit.settings, "fit_metrics": fit.metrics}
    return save_model(fit.model, out_dir / "inverse.json", provenance)


@click.command(short_help="Tune the hybrid controller's PID gains (particle swarm).")
@click.option("--plant", "plant_name", type=click.Choice(_TUNABLE), default="msma",
              show_default=True, help="Plant to control.")
@click.option("--model", "model_path", default=None,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Model JSON, read like hystcomp simulate does; without it an inverse is "
                   "identified from an excitation run and saved as OUT/inverse.json.")
@click.option("--method", type=click.Choice(_METHODS), default="crossover-pso",
              show_default=True, help="Optimiser.")
@click.option("--particles", default=8, show_default=True, type=click.IntRange(min=2),
              help="Swarm size N (even for crossover-pso).")
@click.option("--iterations", default=None, type=click.IntRange(min=0),
              help=f"Iterations after the initial evaluation [default: 50; with {QUICK_ENV}=1: "
                   f"{_QUICK_ITERATIONS}].")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the swarm.")
@click.option("--disturbance", default=None, type=click.FloatRange(min=0),
              help="Max amplitude of the random output interference [output unit] (none if "
                   "omitted).")
@click.option("--duration", default=1.0, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Length [s] of the reference (simulate's default sine at 1 Hz).")
@click.option("--n-operators", default=None, type=click.IntRange(min=1),
              help=f"Stop operators of an inverse identified on the fly [default: 2000; with "
                   f"{QUICK_ENV}=1: {_QUICK_OPERATORS}].")
@click.option("--out", "out_dir", required=True,
              type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
def tune(plant_name, model_path, method, particles, iterations, seed, disturbance, duration,
         n_operators, out_dir) -> None:
    """Tune Kp, Ki, Kd; print the best gains, write gains.json (for simulate --gains),
    tuning.json and convergence.png."""
    from tqdm import tqdm

    from .._atomic import atomic_write
    from ..gains_io import save_gains
    from ..reproduce.config import load_config
    from ..signals import random_interference
    from ..tuning import closed_loop_objective, crossover_pso, evaluate_gains, plot_convergence
    from ..tuning import pso

    if method == "crossover-pso" and particles % 2:
        raise click.BadParameter(f"must be even for crossover-pso; got {particles}",
                                 param_hint="--particles")
    iterations = iterations if iterations is not None else (
        _QUICK_ITERATIONS if quick() else 50)
    cfg = load_config()
    ts = cfg["plant"]["sample_time"]
    if model_path is None:
        n_ops = n_operators or (_QUICK_OPERATORS if quick() else 2000)
        model_path = _identify_on_the_fly(plant_name, n_ops, out_dir, seed=1)
    loop = load_loop(model_path, plant_name, ts, seed=1)
    reference = default_reference(loop, None, None, 1.0, duration, ts)
    d = (None if disturbance is None
         else random_interference(disturbance, ts, reference.t.size * ts, seed=0).values)
    hand = tuple(float(g) for g in cfg["pid"]["hand_tuned"])
    bounds = [(lo, hi) for lo, hi in zip(cfg["tuning"]["bounds_low"],
                                         cfg["tuning"]["bounds_high"])]
    template = loop.hybrid(*hand, ts, form=cfg["pid"]["form"])
    objective = closed_loop_objective(loop.plant, template, reference, d)
    hand_cost = evaluate_gains(objective, hand)
    optimiser = crossover_pso if method == "crossover-pso" else pso
    with tqdm(total=iterations, desc=method, unit="it", leave=False) as bar:
        def progress(partial):
            bar.update(1)
            bar.set_postfix(best=f"{partial.fun:.3e}")

        result = optimiser(objective, hand, bounds, n_particles=particles,
                           max_iter=iterations, seed=seed, callback=progress)
    kp, ki, kd = (float(v) for v in result.x)
    iu, ou = loop.plant.input_unit, loop.plant.output_unit
    click.echo(f"{method} on {plant_name}: {result.nit} iterations, {result.nfev} evaluations; "
               f"reference {reference.values.min():.4g} to {reference.values.max():.4g} {ou}")
    click.echo(f"  best gains  Kp = {kp:.6g} {iu}/{ou}, Ki = {ki:.6g} {iu}/({ou} s), "
               f"Kd = {kd:.6g} {iu} s/{ou}")
    click.echo(f"  best cost   MSE = {result.fun:.6g} {ou}^2 (hand-tuned {hand_cost:.6g} {ou}^2)")
    lo, hi = loop.input_range
    provenance = {"tuner": method, "seed": seed, "particles": particles,
                  "iterations": iterations, "model": str(model_path),
                  "best_cost_mse": _json_number(result.fun), "disturbance": disturbance,
                  "duration": duration}
    save_gains(out_dir / "gains.json", kp=kp, ki=ki, kd=kd, sample_time=ts,
               form=cfg["pid"]["form"], u_min=lo, u_max=hi, input_unit=iu, output_unit=ou,
               provenance=provenance)
    doc = {
        "plant": plant_name, "method": method, "model": str(model_path),
        "particles": particles, "iterations": iterations, "seed": seed,
        "disturbance_amplitude": disturbance, "duration": duration,
        "samples": int(reference.t.size), "bounds": [list(b) for b in bounds],
        "hand_gains": list(hand), "hand_cost": _json_number(hand_cost),
        "best_gains": {"kp": kp, "ki": ki, "kd": kd}, "best_cost": _json_number(result.fun),
        "cost_unit": f"{ou}^2", "gains_units": [f"{iu}/{ou}", f"{iu}/({ou} s)", f"{iu} s/{ou}"],
        "nit": result.nit, "nfev": result.nfev, "success": bool(result.success),
        "message": result.message,
        "best_history": [_json_number(v) for v in result.best_history],
        "mean_history": [_json_number(v) for v in result.mean_history],
    }
    atomic_write(out_dir / "tuning.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    fig = plot_convergence(result, cost_label=f"tracking MSE [{ou}²]")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    atomic_write(out_dir / "convergence.png", buf.getvalue())
    written = ["gains.json", "tuning.json", "convergence.png"]
    if (out_dir / "inverse.json").exists() and Path(model_path) == out_dir / "inverse.json":
        written.insert(0, "inverse.json")
    click.echo(f"wrote {', '.join(written)} to {out_dir}")
