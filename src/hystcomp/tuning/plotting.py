"""Convergence plots of swarm searches (matplotlib is imported only when plotting)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ShapeError
from .result import TuningResult

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_convergence"]


def plot_convergence(results: TuningResult | Sequence[TuningResult], ax: Any = None,
                     labels: Sequence[str] | None = None, cost_label: str = "cost") -> Figure:
    """Best cost (solid) and mean finite cost (dashed) of the swarm against the iteration.

    Parameters
    ----------
    results : TuningResult or sequence of TuningResult
        One search, or several to compare (e.g. crossover PSO against classical PSO).
    ax : matplotlib Axes, optional
        Axes to draw into; a new figure is created when omitted.
    labels : sequence of str, optional
        One legend label per result; the method names by default.
    cost_label : str, default "cost"
        Label of the cost axis, with its unit (e.g. ``"tracking MSE [mm²]"``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding ``ax``. ``plt.show()`` is never called. The cost axis is
        logarithmic when every plotted finite cost is positive.
    """
    runs = [results] if isinstance(results, TuningResult) else list(results)
    names = [r.method for r in runs] if labels is None else list(labels)
    if len(names) != len(runs):
        raise ShapeError(f"labels of plot_convergence must have one entry per result; got "
                         f"{len(names)} labels for {len(runs)} results")
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6.0, 4.0), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    values = []
    for i, (r, name) in enumerate(zip(runs, names)):
        it = np.arange(r.best_history.size)
        colour = f"C{i}"
        ax.plot(it, r.best_history, color=colour, label=f"{name}: best")
        ax.plot(it, r.mean_history, color=colour, linestyle="--", label=f"{name}: mean")
        values.append(np.concatenate([r.best_history, r.mean_history]))
    finite = np.concatenate(values) if values else np.empty(0)
    finite = finite[np.isfinite(finite)]
    if finite.size and np.all(finite > 0):
        ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel(cost_label)
    ax.set_title("Swarm convergence")
    ax.legend()
    return fig
