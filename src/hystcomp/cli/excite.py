"""``hystcomp excite``: run an identification experiment on a built-in plant or a model file,
write the record."""

from __future__ import annotations

import click
import numpy as np

from ._common import SEED, Finite, check_run_size, force_option, out_option, outputs
from ._loop import PLANTS
from ._progress import stages

#: Plants ``excite`` can drive without a model file.
_EXCITABLE = tuple(name for name, entry in PLANTS.items() if not entry.model_is_plant)

#: The ``--signal`` choices and what each is.
SIGNALS = {
    "loops": "nested minor loops over the whole input range "
             "(hystcomp.experiments.identification_excitation)",
    "steps": "step-and-hold: --levels random levels over the input range, each held for "
             "--hold seconds, seeded by --seed, with the largest drift over a hold printed "
             "(hystcomp.experiments.step_hold_excitation; for creep, identify --family "
             "pi-creep)",
    "multirate": "the loops at each of --frequencies in turn, with the loop width measured "
                 "and printed at each rate (hystcomp.experiments.multirate_excitation)",
}

#: The options of each signal (any other signal refuses them when given).
_OPTIONS = {"loops": ("frequency", "periods", "floor"), "steps": ("hold", "levels"),
            "multirate": ("frequencies", "periods", "floor")}

#: ``--frequencies`` by default.
DEFAULT_FREQUENCIES = (0.5, 2.0, 8.0)


class Frequencies(click.ParamType):
    """A comma-separated list of frequencies > 0 (finite)."""

    name = "F1,F2,..."

    def convert(self, value, param, ctx):
        finite = Finite(min=0, min_open=True)
        parts = [p.strip() for p in str(value).split(",")]
        if not all(parts):
            self.fail(f"must be frequencies separated by commas, e.g. 0.5,2,8; got {value!r}",
                      param, ctx)
        return tuple(finite.convert(p, param, ctx) for p in parts)


def _model_plant(path: str, sample_time: float | None, seed):
    """The forward model of the file ``path`` as a noise-free plant
    (:class:`~hystcomp.plants.PIPlant`, the model's own kernel) behind the input range it
    was identified on (the provenance's ``input_range``), at the model's sample time or
    ``--sample-time`` (which must agree with a timed model's), else the default actuator's."""
    from .._validation import agreed_sample_time
    from ..errors import ConfigError
    from ..model_io import load_model, read_provenance
    from ..plants import DEFAULT_SAMPLE_TIME, PIPlant
    from ._loop import _recorded_range, _role

    model = load_model(path)
    provenance = read_provenance(path)
    if _role(model, provenance) != "forward":
        raise ConfigError(f"--plant-model {path} holds an inverse model (y -> u); excite "
                          f"drives a forward model (u -> y)")
    if not callable(getattr(model, "kernel", None)):
        raise ConfigError(f"--plant-model {path}: a {type(model).__name__} has no compiled "
                          f"kernel to run as a plant")
    input_range = _recorded_range(provenance, "input_range")
    if input_range is None:
        raise ConfigError(f"--plant-model {path} records no input range, which the "
                          f"excitation spans (hystcomp identify writes the range it was "
                          f"fitted on)")
    given = [("--sample-time", sample_time),
             ("the sample time of the --plant-model file", getattr(model, "sample_time", None))]
    ts = (DEFAULT_SAMPLE_TIME if all(v is None for _, v in given)
          else agreed_sample_time(given, "hystcomp excite"))
    return PIPlant(model, input_range, seed=seed, sample_time=ts)


def _refuse_foreign(ctx: click.Context, signal: str) -> None:
    """Exit 2 on an option given explicitly that ``--signal`` does not use."""
    used = _OPTIONS[signal]
    for name in sorted({n for names in _OPTIONS.values() for n in names} - set(used)):
        if ctx.get_parameter_source(name).name != "DEFAULT":
            users = [s for s, names in _OPTIONS.items() if name in names]
            raise click.UsageError(f"--{name} applies to --signal {' or '.join(users)}; got "
                                   f"--signal {signal}")


@click.command(short_help="Record an identification experiment on a plant or model file.")
@click.option("--plant", "plant_name", type=click.Choice(_EXCITABLE), default="msma",
              show_default=True, help="Built-in plant to excite.")
@click.option("--plant-model", "plant_model", type=click.Path(exists=True, dir_okay=False),
              default=None,
              help="A forward model file (hystcomp identify) to excite instead of --plant: "
                   "noise-free, over the input range it was identified on, at its sample "
                   "time [default for a rate-independent model: --sample-time, else the MSMA "
                   "actuator's].")
@out_option("out_path", folder=False, required=True,
            help="CSV file to write: t [s], u [input unit], y [output unit].")
@click.option("--signal", type=click.Choice(tuple(SIGNALS)), default="loops", show_default=True,
              help="The excitation: " + "; ".join(f"{k}: {v}" for k, v in SIGNALS.items())
                   + ".")
@click.option("--frequency", default=2.0, show_default=True,
              type=Finite(min=0, min_open=True), help="Excitation frequency [Hz] (loops).")
@click.option("--frequencies", default=",".join(f"{f:g}" for f in DEFAULT_FREQUENCIES),
              type=Frequencies(), show_default=True,
              help="Frequencies [Hz] of multirate, in the order played, each at most 0.05 / "
                   "sample time (20 samples per period).")
@click.option("--periods", default=6, show_default=True, type=click.IntRange(min=1),
              help="Periods of the excitation (the first 2 at full amplitude, then a "
                   "decaying envelope), at each frequency for multirate.")
@click.option("--floor", default=0.1, show_default=True, type=click.FloatRange(0.0, 1.0),
              help="Final envelope, as a fraction of the input range (loops, multirate).")
@click.option("--hold", default=1.0, show_default=True, type=Finite(min=0, min_open=True),
              help="Time each level is held [s] (steps); at least the sample time (the drift "
                   "over a hold is printed from 3 samples on).")
@click.option("--levels", default=20, show_default=True, type=click.IntRange(min=1),
              help="Number of held levels (steps).")
@click.option("--sample-time", default=None, type=Finite(min=0, min_open=True),
              help="Sample time [s] [default: the plant's own].")
@click.option("--seed", default=1, show_default=True, type=SEED,
              help="Seed of the plant's sensor noise, and of the levels of steps.")
@force_option
@click.pass_context
def excite(ctx, plant_name, plant_model, out_path, signal, frequency, frequencies, periods,
           floor, hold, levels, sample_time, seed, force) -> None:
    """Record an identification experiment on a built-in plant or a model file's forward
    model (input/output CSV for identify).

    The default input (--signal loops) sweeps the plant's whole input range with nested minor
    loops (hystcomp.experiments.identification_excitation); steps holds random levels and
    prints the largest drift of the output over a hold (creep; the built-in MSMA plant has
    none, so its drift is at the noise's level); multirate plays the loops at several rates
    and prints the width of the major loop at each (rate dependence: the MSMA plant's coil lag
    and mechanics widen it as the rate rises). Only the measured input and output are written,
    as a real rig would record them.
    """
    from ..datasets import save_csv
    from ..experiments import (HOLD_ROUND_OFF, MAX_CYCLES_PER_SAMPLE, hold_drifts,
                               identification_excitation, multirate_excitation,
                               multirate_loop_widths, record, step_hold_excitation)

    _refuse_foreign(ctx, signal)
    if plant_model is None:
        plant = PLANTS[plant_name].build(sample_time, seed, None, True)
    elif ctx.get_parameter_source("plant_name").name != "DEFAULT":
        raise click.UsageError("give --plant or --plant-model, not both")
    else:
        plant, plant_name = _model_plant(plant_model, sample_time, seed), plant_model
    ts = plant.sample_time
    if signal == "steps" and hold < ts * (1.0 - HOLD_ROUND_OFF):
        raise click.BadParameter(f"must be at least the sample time, {ts:g} s; got {hold:g}",
                                 param_hint="--hold")
    if signal == "multirate" and max(frequencies) > MAX_CYCLES_PER_SAMPLE / ts:
        raise click.BadParameter(f"each must be at most {MAX_CYCLES_PER_SAMPLE:g} / sample time "
                                 f"= {MAX_CYCLES_PER_SAMPLE / ts:g} Hz (20 samples per period); "
                                 f"got {max(frequencies):g}", param_hint="--frequencies")
    n_hold = round(hold / ts)
    seconds = {"loops": periods / frequency, "steps": levels * n_hold * ts,
               "multirate": sum(periods / f for f in frequencies)}[signal]
    check_run_size(seconds / ts, what=f"excite with {seconds / ts:.3g} samples")
    written = outputs([(out_path, "--out")], force=force)
    with stages("excite", 2) as advance:
        advance(f"recording the {plant_name} plant")
        full = min(2, periods)
        if signal == "steps":
            u = step_hold_excitation(plant.input_range, ts, hold=hold, levels=levels, seed=seed)
        elif signal == "multirate":
            u = multirate_excitation(plant.input_range, ts, frequencies=frequencies,
                                     periods=periods, full_periods=full, floor=floor)
        else:
            u = identification_excitation(plant.input_range, ts, frequency=frequency,
                                          periods=periods, full_periods=full, floor=floor)
        data = record(plant, u)
        advance(f"writing {out_path}")
        with written:
            save_csv(data, written.stage(out_path))
    click.echo(f"{plant_name}: {len(data)} samples over {data.t[-1]:.4g} s; u in "
               f"[{data.u.min():.4g}, {data.u.max():.4g}] {data.input_unit}, y in "
               f"[{data.y.min():.4g}, {data.y.max():.4g}] {data.output_unit}")
    span = float(data.y.max() - data.y.min())
    if signal == "steps" and n_hold >= 3:
        drifts = hold_drifts(data.y, n_hold)
        j = int(np.argmax(np.abs(drifts)))
        click.echo(f"largest drift over a hold (mean of its last 10 % minus its 10-20 %): "
                   f"{drifts[j]:.4g} {data.output_unit} ({100 * drifts[j] / span:.3f} % of the "
                   f"output range, hold {j + 1} of {levels}); a plant that creeps drifts here")
    if signal == "multirate":
        widths = multirate_loop_widths(data.u, data.y, ts, frequencies=frequencies,
                                       periods=periods, full_periods=full)
        for f, w in zip(frequencies, widths):
            click.echo(f"loop width at {f:g} Hz: {w:.4g} {data.output_unit} "
                       f"({100 * w / span:.2f} % of the output range; period {full} of {periods})")
    click.echo(f"wrote {out_path}")
