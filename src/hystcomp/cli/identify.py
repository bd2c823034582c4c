"""``hystcomp identify``: fit a PI or inverse-PI model to a measured record."""

from __future__ import annotations

from pathlib import Path

import click

from ._common import Finite, outputs


def _column(value: str) -> int | str:
    return int(value) if value.strip().lstrip("-").isdigit() else value


@click.command()
@click.argument("data", type=click.Path(dir_okay=False))
@click.option("--model", "kind", type=click.Choice(["pi", "inverse-pi"]), default="pi",
              show_default=True, help="Forward PI (play form) or direct inverse PI (stop form).")
@click.option("--operators", default=None, type=click.IntRange(1, 100_000),
              help="Number of operators [default: 20 for pi, 2000 for inverse-pi].")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Model JSON to write; a PNG of the fit is written beside it.")
@click.option("--columns", default=None, help="t,u,y columns as 'T,U,Y' (indices or names).")
@click.option("--t-col", default="0", show_default=True, help="Time column (index or name).")
@click.option("--u-col", default="1", show_default=True, help="Input column (index or name).")
@click.option("--y-col", default="2", show_default=True, help="Output column (index or name).")
@click.option("--header/--no-header", default=None, help="First CSV row is a header "
              "[default: detect].")
@click.option("--train-fraction", default=1.0, show_default=True,
              type=click.FloatRange(0.0, 1.0, min_open=True),
              help="Fit on this leading fraction of the record, validate on the rest.")
@click.option("--monotone", is_flag=True, help="Constrain the weights to >= 0 (invertible).")
@click.option("--method", type=click.Choice(["batch", "recursive"]), default="batch",
              show_default=True, help="Closed-form batch solution or the RWLS recursion.")
@click.option("--forgetting-factor", default=1.0, show_default=True,
              type=Finite(0.0, 1.0, min_open=True))
@click.option("--input-unit", default="", help="Unit of u (metadata).")
@click.option("--output-unit", default="", help="Unit of y (metadata).")
def identify(data, kind, operators, output, columns, t_col, u_col, y_col, header,
             train_fraction, monotone, method, forgetting_factor, input_unit,
             output_unit) -> None:
    """Fit a model to the record DATA (.csv or .npz) and write it as JSON plus a PNG."""
    from ..datasets import load_csv, load_npz
    from ..errors import ConfigError
    from ..identification import fit_inverse_pi, fit_pi
    from ..metrics import fit_metrics
    from ..model_io import save_model
    from ..plotting import plot_fit

    if not output.strip():
        raise click.BadParameter("the output path is empty", param_hint="-o")
    png = Path(output).with_suffix(".png")
    written = outputs([(output, "-o"), (png, "-o (the plot beside the model)")], [data])
    if monotone and method != "batch":
        raise click.BadParameter("needs --method batch (bounded least squares has no "
                                 "recursive form)", param_hint="--monotone")
    if columns is not None:
        parts = [c.strip() for c in columns.split(",")]
        if len(parts) != 3:
            raise ConfigError(f"--columns must be 'T,U,Y'; got {columns!r}")
        t_col, u_col, y_col = parts
    cols = dict(t=_column(t_col), u=_column(u_col), y=_column(y_col))
    units = dict(input_unit=input_unit, output_unit=output_unit)
    if str(data).lower().endswith(".npz"):
        # an NPZ file names its arrays: the default columns are the arrays t, u and y
        ctx = click.get_current_context()
        names = {k: k if ctx.get_parameter_source(f"{k}_col").name == "DEFAULT"
                 and columns is None else str(v) for k, v in cols.items()}
        ds = load_npz(data, **names, **units)
    else:
        ds = load_csv(data, **cols, header=header, **units)
    n_total = len(ds)
    stop = n_total if train_fraction == 1.0 else ds.split_index(train_fraction)
    n_ops = operators if operators is not None else (20 if kind == "pi" else 2000)
    fit = fit_pi if kind == "pi" else fit_inverse_pi
    click.echo(f"{ds.source}: {n_total} samples; fitting {kind} with {n_ops} operators on "
               f"samples [0, {stop})")
    res = fit(ds.u, ds.y, n_operators=n_ops, stop=stop, monotone=monotone, method=method,
              forgetting_factor=forgetting_factor, **units)
    x, target = (ds.u, ds.y) if kind == "pi" else (ds.y, ds.u)
    pred = res.model(x)
    unit = output_unit if kind == "pi" else input_unit
    lines = [("fit", res.metrics)]
    if stop < n_total:
        lines.append(("validation", fit_metrics(target, pred, start=stop)))
    for name, m in lines:
        click.echo(f"{name:>10}: RMSE {m['rmse']:.4g} {unit}  NRMSE {m['nrmse_percent']:.3f} %"
                   f"  max|e| {m['max_abs_error']:.4g} {unit}")
    provenance = {"data_file": str(Path(ds.source).resolve()), "data_sha256": ds.sha256,
                  "columns": {k: v for k, v in cols.items()}, "fit_settings": res.settings,
                  "fit_metrics": res.metrics,
                  "validation_metrics": lines[1][1] if len(lines) > 1 else None}
    names = ("u", "y") if kind == "pi" else ("y", "u")
    fig = plot_fit(ds.t, x, target, pred, split=stop if stop < n_total else None,
                   time_unit=ds.time_unit,
                   x_label=f"{names[0]} [{input_unit if kind == 'pi' else output_unit}]",
                   target_label=f"{names[1]} [{unit}]",
                   title=f"{kind} fit, {n_ops} operators: {Path(ds.source).name}")
    with written:
        save_model(res.model, written.stage(output), provenance)
        fig.savefig(written.stage(png), format="png", dpi=110)
    click.echo(f"wrote {output} and {png}")
