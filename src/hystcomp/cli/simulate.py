"""``hystcomp simulate``: run open-loop or hybrid control of a plant, write plots and signals."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from ._common import SEED, Finite, check_feedforward, check_run_size, outputs

_PLANTS = ("msma", "pi")
_CONTROLLERS = ("open-loop", "hybrid")
_OUTPUTS = ("signals.csv", "tracking.png", "loop.png", "error.png")


def _read_two_columns(path: Path, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``(t, values)`` from a CSV file with two numeric columns, an optional header line and
    ``#`` comment lines."""
    from .._textio import read_csv_rows
    from ..errors import DataFileError

    rows = [(n, r) for n, r in read_csv_rows(path, f"{what} file")
            if any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    values = []
    for k, (line, row) in enumerate(rows):
        try:
            if len(row) != 2:
                raise ValueError(f"{len(row)} columns")
            values.append([float(row[0]), float(row[1])])
        except ValueError as exc:
            if k == 0 and len(row) == 2:  # a header line
                continue
            raise DataFileError(f"{what} file {path}: line {line}: expected two numbers "
                                f"(t, value); got {','.join(row)[:40]!r} ({exc})") from None
    data = np.array(values, dtype=np.float64).reshape(-1, 2)
    if data.shape[0] < 2:
        raise DataFileError(f"{what} file {path} must have two columns (t, value) and at least "
                            f"2 rows; got {data.shape[0]} rows")
    if not np.isfinite(data).all():
        raise DataFileError(f"{what} file {path} contains non-finite values")
    t = data[:, 0].copy()
    if not np.all(np.diff(t) > 0):
        raise DataFileError(f"{what} file {path}: time must be strictly increasing")
    return t, data[:, 1].copy()


def _reference(spec: str, amplitude: float, minimum: float, frequency: float, duration: float,
               sample_time: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    """``(t, yd, Ts)``: the one-sided sine on ``[minimum, minimum + amplitude]`` or a CSV."""
    if spec == "sine":
        from ..signals import one_sided_sinusoid

        ts = 1e-4 if sample_time is None else sample_time
        check_run_size(duration / ts, what=f"simulate with {duration / ts:.3g} samples "
                                           f"(--duration / --sample-time)")
        half = 0.5 * amplitude
        t, yd = one_sided_sinusoid(half, frequency, ts, duration, offset=minimum + half)
        return t, yd, ts
    path = Path(spec)
    if not path.is_file():
        raise click.BadParameter(f"must be 'sine' or an existing CSV file; got {spec!r}",
                                 param_hint="--reference")
    from .._limits import check_memory, text_bytes

    check_memory(text_bytes(path.stat().st_size), f"reading the reference file {path}")
    t, yd = _read_two_columns(path, "reference")
    return t, yd, float(t[1] - t[0]) if sample_time is None else sample_time


def _disturbance(spec: str | None, t: np.ndarray, ts: float, seed: int) -> np.ndarray | None:
    """An amplitude gives the paper's random interference (:func:`random_interference`)."""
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
    from ..signals import random_interference

    return random_interference(amplitude, ts, t.size * ts, seed=seed).values


def _plant_and_inverse(name: str, model, sample_time: float, seed: int):
    """The plant and the inverse model (desired output -> input) for the feedforward.

    ``msma``: ``MSMAActuator(sample_time=Ts)``; a ``StopPIModel`` in the file is an inverse
    identified from data (``hystcomp identify --model inverse-pi``) and is used as it is; a
    forward ``PIModel`` (``--model pi``) is inverted analytically. ``pi``: the file must hold a
    forward ``PIModel``; it *is* the plant and its analytical inverse the feedforward. Model
    units, when recorded, must match the plant: the inverse maps its output unit to its input
    unit.
    """
    from ..errors import ConfigError
    from ..models import PIModel
    from ..plants import MSMAActuator, PIPlant

    if name == "pi":
        if not isinstance(model, PIModel):
            raise ConfigError(f"--plant pi needs a forward PIModel file (hystcomp identify "
                              f"--model pi); got a {type(model).__name__}")
        plant = PIPlant(model, seed=seed)
    else:
        plant = MSMAActuator(sample_time=sample_time, seed=seed)
    inverse = model.inverse() if isinstance(model, PIModel) else model
    check_feedforward(inverse, plant.input_unit, plant.output_unit)
    return plant, inverse


@click.command()
@click.option("--plant", "plant_name", type=click.Choice(_PLANTS), default="msma",
              show_default=True, help="Plant to control.")
@click.option("--controller", "controller_name", type=click.Choice(_CONTROLLERS),
              default="hybrid", show_default=True,
              help="open-loop: u = PI^-1[yd]; hybrid: u = sat(PI^-1[yd] + PID).")
@click.option("--model", "model_path", required=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Model JSON (hystcomp identify / save_model): an inverse PI model "
                   "(stop form) is used as the feedforward; a forward PI model is inverted "
                   "analytically (and is the plant itself with --plant pi).")
@click.option("--reference", "reference_spec", default="sine", show_default=True,
              help="'sine' (one-sided, see --amplitude etc.) or a CSV file with columns t, yd.")
@click.option("--amplitude", default=0.9, show_default=True, type=Finite(min=0),
              help="Peak-to-peak amplitude of the 'sine' reference (output unit).")
@click.option("--minimum", default=0.05, show_default=True, type=Finite(),
              help="Lowest value of the 'sine' reference, where it starts (output unit).")
@click.option("--frequency", default=1.0, show_default=True,
              type=Finite(min=0, min_open=True), help="'sine' frequency [Hz].")
@click.option("--duration", default=1.0, show_default=True,
              type=Finite(min=0, min_open=True), help="'sine' duration [s].")
@click.option("--sample-time", default=None, type=Finite(min=0, min_open=True),
              help="Sample time [s] of the loop (plant, PID, 'sine') [default: 1e-4, or the "
                   "time step of a reference CSV].")
@click.option("--disturbance", "disturbance_spec", default=None,
              help="Output interference: an amplitude A (the paper's bounded random "
                   "interference, |d| <= A, 10 ms knots) or a CSV file with columns t, d.")
@click.option("--seed", default=0, show_default=True, type=SEED,
              help="Seed of the interference; seed + 1 seeds the sensor noise.")
@click.option("--kp", default=0.3, show_default=True, type=Finite(), help="PID Kp [input/output].")
@click.option("--ki", default=200.0, show_default=True, type=Finite(), help="PID Ki [1/s].")
@click.option("--kd", default=0.0, show_default=True, type=Finite(), help="PID Kd [s].")
@click.option("--skip", default=0, show_default=True, type=click.IntRange(min=0),
              help="Samples skipped at the start of the metrics window.")
@click.option("--out", "out_dir", required=True,
              type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
def simulate(plant_name, controller_name, model_path, reference_spec, amplitude, minimum,
             frequency, duration, sample_time, disturbance_spec, seed, kp, ki, kd, skip,
             out_dir) -> None:
    """Simulate open-loop or hybrid control; print the metrics, write 3 PNGs and signals.csv."""
    from ..control import PID, HybridController, InverseFeedforward
    from ..simulate import simulate as run

    from ..model_io import load_model

    files = [Path(spec) for spec in (reference_spec, disturbance_spec)
             if spec is not None and Path(spec).is_file()]
    written = outputs([(out_dir / name, "--out") for name in _OUTPUTS], [model_path, *files])
    t, yd, ts = _reference(reference_spec, amplitude, minimum, frequency, duration, sample_time)
    if skip >= t.size - 1:
        raise click.BadParameter(f"must leave at least 2 of the {t.size} samples; got {skip}",
                                 param_hint="--skip")
    d = _disturbance(disturbance_spec, t, ts, seed)
    plant, inverse = _plant_and_inverse(plant_name, load_model(model_path), ts, seed + 1)
    if controller_name == "open-loop":
        controller = InverseFeedforward(inverse)
    else:
        lo, hi = plant.input_range
        controller = HybridController(inverse, PID(kp, ki, kd, ts), u_min=lo, u_max=hi)
    result = run(plant, controller, yd, d, sample_time=ts, start=skip)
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
    with written:
        written.stage(out_dir / "signals.csv").write_text(result.to_csv_text(), encoding="utf-8")
        for name, fig in result.plot().items():
            fig.savefig(written.stage(out_dir / f"{name}.png"), format="png", dpi=120)
    click.echo(f"wrote signals.csv, tracking.png, loop.png, error.png to {out_dir}")
