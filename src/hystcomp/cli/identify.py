"""``hystcomp identify``: fit a model family to a measured record and write the model file."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np

from ..errors import ValidationError
from ..model_registry import Family, FitOption, families
from ._common import (Finite, family_option, force_option, n_operators_option, out_option,
                      outputs, plot_option)
from ._settings import QUICK_ENV, quick


def _column(value: str) -> int | str:
    return int(value) if value.strip().lstrip("-").isdigit() else value


@dataclass(frozen=True)
class AutoResult:
    """The selected model as ``identify`` reports it: the fields of a ``FitResult`` and the
    selection table (``report``)."""

    model: object
    metrics: dict
    settings: dict
    report: str


def _fit_auto(data, *, start: int, stop: int, warmup: int | None, purpose: str,
              timed: bool = False) -> AutoResult:
    from ..identification.cross_validation import select_family

    sel = select_family(data.u, data.y, purpose=purpose, start=start, stop=stop, warmup=warmup,
                        sample_time=data.sample_time if timed else None,
                        input_unit=data.input_unit, output_unit=data.output_unit)
    best = sel.result
    return AutoResult(best.model, best.metrics,
                      {**best.settings, "selected": sel.best, "selection": sel.records(),
                       **sel.settings}, sel.format_table())


#: The model families of ``--family`` (:mod:`hystcomp.model_registry`; and ``auto``).
FAMILIES: dict[str, Family] = families()


def _fit_options() -> dict[str, list[tuple[str, FitOption]]]:
    """The options of the families' fits (:attr:`Family.fit_options`) by keyword: the
    families that offer it, each with its descriptor (one kind for all, its bounds each
    family's, :func:`hystcomp.model_registry.register_family`)."""
    table: dict[str, list[tuple[str, FitOption]]] = {}
    for name, fam in FAMILIES.items():
        for opt in fam.fit_options:
            table.setdefault(opt.keyword, []).append((name, opt))
    return table


#: identify's options of the families' fits, by keyword.
FIT_OPTIONS = _fit_options()


def _fit_option(uses: list[tuple[str, FitOption]]) -> click.Option:
    """The option of a family fit option, offered by the families of ``uses``, its help
    each family's meaning, default and allowed values: not given, it is None (the fit's
    default applies). The parser takes any value of the kind;
    :func:`_given_fit_options` checks it against the chosen family's bounds."""
    opt = uses[0][1]
    text = "; ".join(f"{name}: {o.help}" + (f" [{'; '.join(notes)}]" if (notes := [
        *([] if o.default is None else [f"default: {_value_text(o, o.default)}"]),
        *([f"allowed: {o.allowed}"] if o.allowed else [])]) else "") for name, o in uses)
    if opt.kind == "flag":
        return click.Option([f"{opt.flag}/--no-{opt.flag[2:]}", opt.keyword], default=None,
                            help=text + ".")
    return click.Option([opt.flag, opt.keyword], type=click.INT if opt.kind == "int"
                        else Finite(), default=None, nargs=2 if opt.kind == "range" else 1,
                        metavar="LOW HIGH" if opt.kind == "range" else None, help=text + ".")


def _with_fit_options(command: click.Command) -> click.Command:
    """``command`` with the options of :data:`FIT_OPTIONS` after ``--n-operators``."""
    taken = {o for p in command.params for o in (*p.opts, *p.secondary_opts, p.name)}
    at = next(i for i, p in enumerate(command.params) if p.name == "n_operators") + 1
    for keyword, uses in FIT_OPTIONS.items():
        param = _fit_option(uses)
        clash = sorted({*param.opts, *param.secondary_opts, keyword} & taken)
        if clash:
            raise ValidationError(f"fit option {uses[0][1].flag} of family {uses[0][0]!r} "
                                  f"must not be an option of identify itself; got {clash[0]!r}")
        command.params.insert(at, param)
        at += 1
    return command


def _given_fit_options(ctx: click.Context, kind: str, family: Family | None,
                       values: dict) -> dict:
    """The fit options set on the command line (keyword -> value), refused (one line)
    for a family that does not offer them or outside the family's bounds or choices; a
    range's ends in order."""
    given = {kw: v for kw, v in values.items() if ctx.get_parameter_source(kw).name != "DEFAULT"}
    offered = {} if family is None else {o.keyword: o for o in family.fit_options}
    for kw, value in given.items():
        flag = FIT_OPTIONS[kw][0][1].flag
        if kw not in offered:
            owners = ", ".join(name for name, _ in FIT_OPTIONS[kw])
            raise click.BadParameter(f"applies to {owners} only, not {kind!r}",
                                     param_hint=flag)
        opt = offered[kw]
        for v in (value if opt.kind == "range" else () if opt.kind == "flag" else (value,)):
            if not opt.admits(v):
                raise click.BadParameter(f"must be {opt.allowed} for {kind}; got "
                                         f"{_value_text(opt, v)}", param_hint=flag)
        if opt.kind == "range" and not value[0] < value[1]:
            raise click.BadParameter(f"must be LOW HIGH with LOW < HIGH; got {value[0]:g} "
                                     f"{value[1]:g}", param_hint=flag)
    return given


def _value_text(opt: FitOption, value) -> str:
    """A value of the fit option (or one end of a range) as the command line writes it."""
    if opt.kind == "range" and not isinstance(value, (int, float)):
        return " ".join(f"{float(v):g}" for v in value)
    if opt.kind == "range":
        return f"{float(value):g}"
    return f"{value:g}" if opt.kind == "float" else str(value)


def _spelled(opt: FitOption, value) -> str:
    """A fit option as the command line gives it."""
    if opt.kind == "flag":
        return opt.flag if value else f"--no-{opt.flag[2:]}"
    return f"{opt.flag} {_value_text(opt, value)}"


def _tagged(tag: str) -> list[str]:
    return [name for name, f in FAMILIES.items() if tag in f.tags]


#: ``--family auto``: what it does.
AUTO_HELP = (f"cross-validate {', '.join(_tagged('candidate'))} over the blocks of the fit "
             "window where the input moves, rank by the exact inverse's score (--for "
             "compensation) or the forward one (--for prediction) and refit the best on the "
             "whole window (hystcomp.identification.cross_validation); with --timed also "
             f"{', '.join(_tagged('timed'))} at the record's sample time, blocks with their "
             "holds and, at several rates, scored at rates their fit did not see")


def _fit(family: Family, ds, start: int, stop: int, options: dict):
    """The family's fit over samples ``[start, stop)`` of the record ``ds`` (a ``timed``
    family's at the record's sample time); a refused fit's one line ends with the hint to let
    ``--family auto`` choose the family."""
    from ..errors import FitRejectedError

    timed = {"sample_time": ds.sample_time} if "timed" in family.tags else {}
    try:
        return family.fit_model(ds.u, ds.y, start=start, stop=stop, input_unit=ds.input_unit,
                                output_unit=ds.output_unit, **timed, **options)
    except FitRejectedError as exc:
        raise FitRejectedError(f"{exc}; {AUTO_HINT}") from None


#: What a refused fit's message suggests.
AUTO_HINT = (f"--family auto compares {', '.join(_tagged('candidate'))} on held-out blocks of "
             f"the record and writes the best one that passes")
#: The line after the figures of a fit whose family was not chosen (``--family`` not given).
DEFAULT_HINT = ("note: pi is the default family, for symmetric loops; a loop that saturates "
                "or is asymmetric lies outside its class (docs: Model families): " + AUTO_HINT)


def _warmup_samples(ds, k0: int, k1: int, seconds: float | None) -> int | None:
    """The samples of the window ``[k0, k1)`` before ``t[k0] + seconds`` (None: not given);
    at least 2 samples of the window must remain to be fitted."""
    if seconds is None:
        return None
    n = int(np.searchsorted(ds.t[k0:k1], ds.t[k0] + seconds, side="left"))
    if n > k1 - k0 - 2:
        raise click.BadParameter(f"{seconds:g} {ds.time_unit} leaves {k1 - k0 - n} of the "
                                 f"window's {k1 - k0} samples to fit; at least 2 are needed "
                                 f"(at most {ds.t[k1 - 2] - ds.t[k0]:.6g} {ds.time_unit})",
                                 param_hint="--warmup")
    return n


def _require_inverse(model, kind: str) -> None:
    """Refuse (exit 2, one line) a forward model without an inverse: simulate, tune and export
    would refuse its file."""
    from ..errors import InversionError

    try:
        model.inverse()
    except InversionError as exc:
        raise click.UsageError(f"the fitted {kind} model is not invertible ({exc}); simulate, "
                               f"tune and export need its inverse: fit with --method batch, "
                               f"or give --allow-non-invertible to write it anyway") from None


def _window(ds, start, stop, train_fraction) -> tuple[int, int]:
    if train_fraction != 1.0 and stop is not None:
        raise click.UsageError("give --stop or --train-fraction, not both")
    k0, k1 = ds.window(start, stop)
    if train_fraction != 1.0:
        n_fit = int(round(train_fraction * (k1 - k0)))
        if n_fit < 2:
            raise click.BadParameter(f"leaves {n_fit} fit samples of {k1 - k0}; at least 2 are "
                                     f"needed", param_hint="--train-fraction")
        k1 = k0 + n_fit
        if len(ds) - k1 < 2:
            raise click.BadParameter(f"leaves {len(ds) - k1} validation samples; at least 2 "
                                     f"are needed", param_hint="--train-fraction")
    return k0, k1


def _errors_of(forward: bool) -> str:
    """What the metric lines measure: a forward model's output, an inverse's input."""
    if forward:
        return ("errors of the output y the model predicts from the measured input u "
                "(NRMSE: RMSE in % of y's range over the fit window):")
    return ("errors of the input u the inverse predicts from the measured output y "
            "(NRMSE: RMSE in % of u's range over the fit window, not of y's):")


def _metric_line(name: str, m: dict, unit: str, target: str) -> str:
    return (f"{name:>10}: RMSE {m['rmse']:.4g} {unit}  NRMSE {m['nrmse_percent']:.3f} % of "
            f"the fit window's {target} range  max|e| {m['max_abs_error']:.4g} {unit}")


@_with_fit_options
@click.command(short_help="Fit a model to a measured record; write the model file.")
@click.argument("data", type=click.Path(dir_okay=False))
@family_option("kind", type=click.Choice([*FAMILIES, "auto"]), default="pi",
              show_default=True,
              help="; ".join([*(f"{k}: {f.help}" for k, f in FAMILIES.items()),
                              f"auto: {AUTO_HELP}"]) + ".")
@n_operators_option(default=None, type=click.IntRange(1, 100_000),
                    help="Number of operators, plays or grid levels [default: " + ", ".join(
                        f"{f.default_size} for {k}" for k, f in FAMILIES.items())
                    + f"; with {QUICK_ENV}=1: " + ", ".join(
                        f"{f.quick_size}" for f in FAMILIES.values()) + "].")
@out_option("output", folder=False, required=True,
            help="Model JSON to write; a PNG of the fit is written beside it (not with "
                 "--no-plot).")
@click.option("--columns", default=None, help="t,u,y columns as 'T,U,Y' (indices or names).")
@click.option("--t-col", default="0", show_default=True, help="Time column (index or name).")
@click.option("--u-col", default="1", show_default=True, help="Input column (index or name).")
@click.option("--y-col", default="2", show_default=True, help="Output column (index or name).")
@click.option("--header/--no-header", default=None, help="First CSV row is a header "
              "[default: detect].")
@click.option("--delimiter", default=",", show_default=True, help="CSV field delimiter.")
@click.option("--start", default=None, type=Finite(),
              help="Fit window start [s] (operators still run from the first sample).")
@click.option("--stop", default=None, type=Finite(),
              help="Fit window end [s]; the samples after it validate the model.")
@click.option("--warmup", default=None, type=Finite(0.0),
              help="Warm-up [s] at the start of the fit window: its samples drive the "
                   "operators from rest but are not fitted [default: the operators' initial "
                   "state is estimated from the record's first turning points].")
@click.option("--train-fraction", default=1.0, show_default=True,
              type=click.FloatRange(0.0, 1.0, min_open=True),
              help="Fit on this leading fraction of the window, validate on the rest of the "
                   "record (instead of --stop).")
@click.option("--monotone/--no-monotone", default=None,
              help="Constrain the weights to >= 0 (a monotone, invertible model) [default: on "
                   "with --method batch].")
@click.option("--band", default=None, type=click.FloatRange(0.0, 0.5),
              help=", ".join(_tagged("weighted")) + ": outer fraction of the output range "
                   "weighted 1e-4 (dead zone and saturation) [default: 0.02].")
@click.option("--method", type=click.Choice(["batch", "recursive"]), default="batch",
              show_default=True, help="Closed-form batch solution or the RWLS recursion.")
@click.option("--solver", type=click.Choice(["qr", "seminormal"]), default="seminormal",
              show_default=True,
              help="Batch solver: corrected semi-normal equations (as in hystcomp reproduce) "
                   "or Householder QR (about 2x slower at 2000 operators).")
@click.option("--forgetting-factor", default=1.0, show_default=True,
              type=Finite(0.0, 1.0, min_open=True))
@click.option("--for", "purpose", type=click.Choice(["compensation", "prediction"]),
              default="compensation", show_default=True,
              help="auto: what the model is for; compensation ranks the families by their "
                   "exact inverse (input predicted from the measured output), prediction by "
                   "the forward output.")
@click.option("--timed", is_flag=True,
              help="auto: also rank the families that run at a sample time ("
                   + ", ".join(_tagged("timed")) + ") at the record's, on blocks that keep "
                   "the holds and, on a record at several rates, score each rate after a fit "
                   "on the others.")
@click.option("--allow-non-invertible", is_flag=True,
              help="Write a forward model that has no inverse (e.g. from --method recursive); "
                   "simulate, tune and export refuse such a model.")
@click.option("--input-unit", default="", help="Unit of u [default: from the CSV header "
              "'u [unit]'].")
@click.option("--output-unit", default="", help="Unit of y [default: from the CSV header "
              "'y [unit]'].")
@plot_option("the PNG of the fit beside the model", "only the model JSON")
@force_option
def identify(data, kind, n_operators, output, columns, t_col, u_col, y_col, header, delimiter,
             start, stop, warmup, train_fraction, monotone, band, method, solver,
             forgetting_factor, purpose, timed, allow_non_invertible, input_unit, output_unit,
             plot, force, **fit_options) -> None:
    """Fit a model to the record DATA (.csv or .npz) and write it as JSON plus a PNG (not
    with --no-plot)."""
    from ..datasets import load_csv, load_npz
    from ..errors import ConfigError
    from ..identification.history import history_state, run_from
    from ..metrics import fit_metrics
    from ..model_io import save_model
    from ._progress import working

    auto = kind == "auto"
    family = None if auto else FAMILIES[kind]
    tags = frozenset() if auto else family.tags
    if band is not None and "weighted" not in tags:
        raise click.BadParameter(f"applies to weighted families only, not {kind!r}",
                                 param_hint="--band")
    ctx = click.get_current_context()
    fit_given = _given_fit_options(ctx, kind, family, fit_options)
    png = Path(output).with_suffix(".png")
    written = outputs([(output, "--out")] + ([(png, "--out (the plot beside the model)")]
                                             if plot else []), [data], force=force)
    if "least_squares" not in tags:
        given = [f"--{n.replace('_', '-')}" for n in ("method", "solver", "forgetting_factor",
                                                      "monotone")
                 if ctx.get_parameter_source(n).name != "DEFAULT"]
        if given:
            raise click.BadParameter(f"applies to the least-squares families "
                                     f"({', '.join(_tagged('least_squares'))}) only, not "
                                     f"{kind!r}", param_hint=given[0])
    if auto and n_operators is not None:
        raise click.UsageError("--family auto fits each family at a size that suits the window: "
                               "give no --n-operators")
    for name, hint in (("purpose", "--for"), ("timed", "--timed")):
        if not auto and ctx.get_parameter_source(name).name != "DEFAULT":
            raise click.BadParameter(f"applies to --family auto only, not {kind!r}",
                                     param_hint=hint)
    if monotone and method != "batch":
        raise click.BadParameter("needs --method batch (bounded least squares has no "
                                 "recursive form)", param_hint="--monotone")
    if columns is not None:
        parts = [c.strip() for c in columns.split(",")]
        if len(parts) != 3:
            raise ConfigError(f"--columns must be 'T,U,Y'; got {columns!r}")
        t_col, u_col, y_col = parts
    if len(delimiter) != 1:
        raise click.BadParameter(f"must be one character; got {delimiter!r}",
                                 param_hint="--delimiter")
    cols = dict(t=_column(t_col), u=_column(u_col), y=_column(y_col))
    units = dict(input_unit=input_unit, output_unit=output_unit)
    if str(data).lower().endswith(".npz"):
        # an NPZ file names its arrays: the default columns are the arrays t, u and y
        names = {k: k if ctx.get_parameter_source(f"{k}_col").name == "DEFAULT"
                 and columns is None else str(v) for k, v in cols.items()}
        ds = load_npz(data, **names, **units)
    else:
        ds = load_csv(data, **cols, header=header, delimiter=delimiter, **units)
    k0, k1 = _window(ds, start, stop, train_fraction)
    n_warm = _warmup_samples(ds, k0, k1, warmup)
    if n_warm is not None and not auto and not family.fit_takes("warmup"):
        raise click.BadParameter(f"the fit of {kind!r} takes no warm-up", param_hint="--warmup")
    if auto:
        n_ops, size = None, "each family's default size"
    else:
        n_ops = n_operators if n_operators is not None else (
            family.quick_size if quick() else family.default_size)
        size = f"{n_ops} {family.size_label}"
    if monotone is None:
        monotone = method == "batch"
    options = {} if auto else {family.size: n_ops, **({} if band is None else {"band": band}),
                               **({} if n_warm is None else {"warmup": n_warm}), **fit_given}
    if "least_squares" in tags:
        options.update(monotone=monotone, method=method, solver=solver,
                       forgetting_factor=forgetting_factor)
    n_total = len(ds)
    settings = "".join(f", {_spelled(FIT_OPTIONS[kw][0][1], v)}" for kw, v in fit_given.items())
    click.echo(f"{ds.source}: {n_total} samples; fitting {kind} with {size}{settings} on "
               f"t in [{ds.t[k0]:.6g}, {ds.t[k1 - 1]:.6g}] {ds.time_unit} (samples [{k0}, "
               f"{k1})){', monotone' if monotone and not auto else ''}"
               + (f", the first {n_warm} as warm-up" if n_warm else ""))
    with working(f"fitting {kind} ({size}, {k1 - k0} samples)"):
        res = (_fit_auto(ds, start=k0, stop=k1, warmup=n_warm, purpose=purpose, timed=timed)
               if auto
               else _fit(family, ds, k0, k1, options))
    if auto:
        click.echo(res.report)
    role = "forward" if auto else family.role
    forward = role == "forward"
    # a family without an inverse (inverse kind "none") is written as it is: simulate and tune
    # refuse its file with the family's not_a_compensator reason
    if forward and not allow_non_invertible and (auto or family.inverse != "none"):
        _require_inverse(res.model, kind)
    x, target = (ds.u, ds.y) if forward else (ds.y, ds.u)
    x_unit, unit = ((ds.input_unit, ds.output_unit) if forward
                    else (ds.output_unit, ds.input_unit))
    # the model runs from the state after the fit's history (the rest state when it has none)
    history = res.settings.get("history") or []
    if history:
        click.echo(f"initial state: the history {' -> '.join(f'{v:.4g}' for v in history)} "
                   f"estimated from the record's first turning points (the saved model starts "
                   f"at rest; --warmup 0 fits from rest)")
    pred = run_from(res.model, x, history_state(res.model, history))
    lines = [("fit", res.metrics)]
    if k1 < n_total:
        # normalised like the fit line (by the fit window's target range), so the two compare
        validation = fit_metrics(target, pred, start=k1)
        span = float(target[k0:k1].max() - target[k0:k1].min())
        lines.append(("validation", {**validation, "nrmse_percent":
                                     100.0 * validation["rmse"] / span}))
    names = ("u", "y") if forward else ("y", "u")
    click.echo(_errors_of(forward))
    for name, m in lines:
        click.echo(_metric_line(name, m, unit or "(no unit)", names[1]))
    if ctx.get_parameter_source("kind").name == "DEFAULT":
        click.echo(DEFAULT_HINT)
    y_fit = ds.y[k0:k1]
    provenance = {"data_file": str(Path(ds.source).resolve()), "data_sha256": ds.sha256,
                  "columns": dict(cols), "role": role,
                  "window_s": [float(ds.t[k0]), float(ds.t[k1 - 1])],
                  "output_range": [float(y_fit.min()), float(y_fit.max())],
                  "input_range": [float(ds.u[k0:k1].min()), float(ds.u[k0:k1].max())],
                  "fit_settings": res.settings, "fit_metrics": res.metrics,
                  "validation_metrics": lines[1][1] if len(lines) > 1 else None}
    with written:
        save_model(res.model, written.stage(output), provenance)
        if plot:
            from ..plotting import plot_fit

            fig = plot_fit(ds.t, x, target, pred, split=k1 if k1 < n_total else None,
                           time_unit=ds.time_unit, x_label=f"{names[0]} [{x_unit or 'no unit'}]",
                           target_label=f"{names[1]} [{unit or 'no unit'}]",
                           title=f"{kind} fit, {size}: {Path(ds.source).name}")
            fig.savefig(written.stage(png), format="png", dpi=110)
    click.echo(f"wrote {output} and {png}" if plot else f"wrote {output}")
