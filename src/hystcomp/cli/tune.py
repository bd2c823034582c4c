"""``hystcomp tune``: tune the hybrid controller's PID gains with a particle swarm."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import click

_METHODS = ("crossover-pso", "pso", "robust")


def _json_number(value: float) -> float | None:
    """``value`` as a float, or None (JSON null) when it is inf or nan (diverged / no cost)."""
    v = float(value)
    return v if math.isfinite(v) else None


@click.command()
@click.option("--plant", "plant_name", type=click.Choice(("msma",)), default="msma",
              show_default=True, help="Plant to control.")
@click.option("--model", "model_path", default=None,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Inverse model JSON (hystcomp.model_io); identified on the fly if omitted.")
@click.option("--method", type=click.Choice(_METHODS), default="crossover-pso",
              show_default=True, help="Optimiser.")
@click.option("--particles", default=8, show_default=True, type=click.IntRange(min=2),
              help="Swarm size N (even for crossover-pso).")
@click.option("--iterations", default=50, show_default=True, type=click.IntRange(min=0),
              help="Iterations after the initial evaluation.")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the swarm.")
@click.option("--disturbance", default=None, type=click.FloatRange(min=0),
              help="Max amplitude [mm] of the random output interference (none if omitted).")
@click.option("--duration", default=1.0, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Reference length [s] (1 s = 10,000 samples).")
@click.option("--n-operators", default=2000, show_default=True, type=click.IntRange(min=1),
              help="Stop operators of an inverse identified on the fly.")
@click.option("--out", "out_dir", required=True,
              type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
def tune(plant_name, model_path, method, particles, iterations, seed, disturbance, duration,
         n_operators, out_dir) -> None:
    """Tune Kp, Ki, Kd; print the best gains, write convergence.png and tuning.json."""
    from tqdm import tqdm

    from .._atomic import atomic_write
    from ..model_io import load_model
    from ..tuning import crossover_pso, evaluate_gains, plot_convergence, pso, robust
    from ..reproduce.tuning_problem import msma_tuning_problem

    if method == "crossover-pso" and particles % 2:
        raise click.BadParameter(f"must be even for crossover-pso; got {particles}",
                                 param_hint="--particles")
    if model_path is None:
        click.echo(f"no --model given: identifying an inverse model ({n_operators} stop "
                   "operators) from an excitation run of the plant")
        inverse = None
    else:
        inverse = load_model(model_path)
    problem = msma_tuning_problem(inverse, duration=duration, disturbance_amplitude=disturbance,
                                  n_operators=n_operators)
    hand_cost = evaluate_gains(problem.objective, problem.hand_gains)
    optimiser = {"crossover-pso": crossover_pso, "pso": pso, "robust": robust}[method]
    # robust reports once per restart (its default: 5)
    steps = 5 if method == "robust" else iterations
    with tqdm(total=steps, desc=method, unit="it", leave=False) as bar:
        def progress(partial):
            bar.update(1)
            bar.set_postfix(best=f"{partial.fun:.3e}")

        result = optimiser(problem.objective, problem.hand_gains, problem.bounds,
                           n_particles=particles, max_iter=iterations, seed=seed,
                           callback=progress)
    kp, ki, kd = (float(v) for v in result.x)
    click.echo(f"{method} on {plant_name}: {result.nit} iterations, {result.nfev} evaluations")
    click.echo(f"  best gains  Kp = {kp:.6g} T/mm, Ki = {ki:.6g} T/(mm s), Kd = {kd:.6g} T s/mm")
    click.echo(f"  best cost   MSE = {result.fun:.6g} mm^2 (hand-tuned {hand_cost:.6g} mm^2)")
    doc = {
        "plant": plant_name, "method": method, "model": None if model_path is None
        else str(model_path), "particles": particles, "iterations": iterations, "seed": seed,
        "disturbance_amplitude": disturbance, "duration": duration,
        "samples": int(len(problem.reference.values)), "bounds": [list(b) for b in problem.bounds],
        "hand_gains": list(problem.hand_gains), "hand_cost": _json_number(hand_cost),
        "best_gains": {"kp": kp, "ki": ki, "kd": kd}, "best_cost": _json_number(result.fun),
        "nit": result.nit, "nfev": result.nfev, "success": bool(result.success),
        "message": result.message,
        "best_history": [_json_number(v) for v in result.best_history],
        "mean_history": [_json_number(v) for v in result.mean_history],
    }
    atomic_write(out_dir / "tuning.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    fig = plot_convergence(result)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    atomic_write(out_dir / "convergence.png", buf.getvalue())
    click.echo(f"wrote tuning.json and convergence.png to {out_dir}")
