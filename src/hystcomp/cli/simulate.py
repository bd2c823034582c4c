"""``hystcomp simulate``: run open-loop or hybrid control of a plant, write plots and signals."""

from __future__ import annotations

import io
from pathlib import Path

import click
import numpy as np

_PLANTS = ("msma",)
_CONTROLLERS = ("open-loop", "hybrid")


def _read_two_columns(path: Path, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``(t, values)`` from a CSV file with two numeric columns and an optional header line."""
    from ..errors import DataFileError

    try:
        data = np.genfromtxt(path, delimiter=",", dtype=np.float64, comments="#",
                             skip_header=0, invalid_raise=True)
        if data.ndim == 2 and np.isnan(data[0]).all():
            data = data[1:]
    except ValueError as exc:
        raise DataFileError(f"{what} file {path} is not a two-column numeric CSV ({exc})") \
            from None
    if data.ndim != 2 or data.shape[1] != 2 or data.shape[0] < 2:
        raise DataFileError(f"{what} file {path} must have two columns (t, value) and at least "
                            f"2 rows; got shape {data.shape}")
    if not np.isfinite(data).all():
        raise DataFileError(f"{what} file {path} contains non-numeric or non-finite values")
    return data[:, 0].copy(), data[:, 1].copy()


def _reference(spec: str, amplitude: float, frequency: float, duration: float,
               sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    if spec == "sine":
        t = np.arange(int(round(duration / sample_time)) + 1) * sample_time
        return t, 0.5 * amplitude * (1.0 - np.cos(2.0 * np.pi * frequency * t))
    path = Path(spec)
    if not path.is_file():
        raise click.BadParameter(f"must be 'sine' or an existing CSV file; got {spec!r}",
                                 param_hint="--reference")
    return _read_two_columns(path, "reference")


def _disturbance(spec: str | None, t: np.ndarray, seed: int) -> np.ndarray | None:
    if spec is None:
        return None
    try:
        amplitude = float(spec)
    except ValueError:
        path = Path(spec)
        if not path.is_file():
            raise click.BadParameter(f"must be an amplitude or an existing CSV file; got "
                                     f"{spec!r}", param_hint="--disturbance") from None
        _, d = _read_two_columns(path, "disturbance")
        if d.size != t.size:
            raise click.BadParameter(f"file has {d.size} rows but the reference has {t.size}",
                                     param_hint="--disturbance")
        return d
    if not (np.isfinite(amplitude) and amplitude >= 0):
        raise click.BadParameter(f"amplitude must be finite and >= 0; got {spec!r}",
                                 param_hint="--disturbance")
    return np.random.default_rng(seed).uniform(-amplitude, amplitude, t.size)


def _plant(name: str):
    try:
        from ..plants import MSMAActuator
    except ImportError:
        raise click.ClickException("plant 'msma' is not available in this build "
                                   "(hystcomp.plants.MSMAActuator is missing)") from None
    return MSMAActuator()


def _save_png(fig, path: Path) -> None:
    from .._atomic import atomic_write

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    atomic_write(path, buf.getvalue())


@click.command()
@click.option("--plant", "plant_name", type=click.Choice(_PLANTS), default="msma",
              show_default=True, help="Plant to control.")
@click.option("--controller", "controller_name", type=click.Choice(_CONTROLLERS),
              default="hybrid", show_default=True,
              help="open-loop: u = PI^-1[yd]; hybrid: u = sat(PI^-1[yd] + PID).")
@click.option("--model", "model_path", required=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Inverse model file (maps displacement to actuator input).")
@click.option("--reference", "reference_spec", default="sine", show_default=True,
              help="'sine' (one-sided, see --amplitude etc.) or a CSV file with columns t, yd.")
@click.option("--amplitude", default=1.0, show_default=True, type=click.FloatRange(min=0),
              help="Peak-to-peak amplitude of the 'sine' reference (output unit).")
@click.option("--frequency", default=1.0, show_default=True,
              type=click.FloatRange(min=0, min_open=True), help="'sine' frequency [Hz].")
@click.option("--duration", default=3.0, show_default=True,
              type=click.FloatRange(min=0, min_open=True), help="'sine' duration [s].")
@click.option("--sample-time", default=1e-3, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Sample time [s] of the 'sine' reference and of the PID.")
@click.option("--disturbance", "disturbance_spec", default=None,
              help="Output interference: an amplitude A (uniform random in [-A, A]) or a CSV "
                   "file with columns t, d.")
@click.option("--seed", default=0, show_default=True, type=int,
              help="Seed of the random interference.")
@click.option("--kp", default=0.0161, show_default=True, type=float, help="PID Kp.")
@click.option("--ki", default=0.00004, show_default=True, type=float, help="PID Ki.")
@click.option("--kd", default=0.0242, show_default=True, type=float, help="PID Kd.")
@click.option("--skip", default=0, show_default=True, type=click.IntRange(min=0),
              help="Samples skipped at the start of the metrics window.")
@click.option("--out", "out_dir", required=True,
              type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
def simulate(plant_name, controller_name, model_path, reference_spec, amplitude, frequency,
             duration, sample_time, disturbance_spec, seed, kp, ki, kd, skip, out_dir) -> None:
    """Simulate open-loop or hybrid control; print the metrics, write 3 PNGs and signals.csv."""
    from types import SimpleNamespace

    from .._atomic import atomic_write
    from ..control import PID, HybridController, InverseFeedforward
    from ..simulate import simulate as run

    t, yd = _reference(reference_spec, amplitude, frequency, duration, sample_time)
    d = _disturbance(disturbance_spec, t, seed)
    plant = _plant(plant_name)
    from ..model_io import load_model

    inverse = load_model(model_path)
    if controller_name == "open-loop":
        controller = InverseFeedforward(inverse)
    else:
        lo, hi = plant.input_range
        controller = HybridController(inverse, PID(kp, ki, kd, sample_time), u_min=lo, u_max=hi)
    result = run(plant, controller, SimpleNamespace(t=t, values=yd), d, start=skip)
    unit = result.output_unit
    click.echo(f"{controller_name} control of {plant_name}, {t.size} samples"
               + (" (DIVERGED)" if result.diverged else ""))
    for name, value in result.metrics.items():
        if name.endswith("percent"):
            suffix = " %"
        elif unit:
            suffix = f" {unit}^2" if name == "mse" else f" {unit}"
        else:
            suffix = ""
        click.echo(f"  {name:20s} {value:.6g}{suffix}")
    atomic_write(out_dir / "signals.csv", result.to_csv_text())
    for name, fig in result.plot().items():
        _save_png(fig, out_dir / f"{name}.png")
    click.echo(f"wrote signals.csv, tracking.png, loop.png, error.png to {out_dir}")
