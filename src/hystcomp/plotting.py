"""Figures. Each function takes data and returns a :class:`matplotlib.figure.Figure`.

Figures are built without pyplot (no global state, no GUI backend); save them with
``fig.savefig(path)``. matplotlib is imported inside the functions so ``import hystcomp``
stays light.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot_fit"]


def plot_fit(t, x, measured, predicted, *, split: int | None = None, time_unit: str = "s",
             x_label: str = "input", target_label: str = "output", title: str = ""):
    """Measured vs predicted over time, and the loop ``target`` against ``x``.

    Parameters
    ----------
    t : array_like, shape (N,), or None
        Time; None plots against the sample index.
    x : array_like, shape (N,)
        The model input (``u`` for a forward model, ``y`` for an inverse model).
    measured, predicted : array_like, shape (N,)
        The regression target and the model output.
    split : int, optional
        First validation sample; drawn as a vertical line.
    time_unit, x_label, target_label, title : str
    """
    from matplotlib.figure import Figure

    x = np.asarray(x, float)
    xlabel = "sample" if t is None else f"time [{time_unit}]"
    t = np.arange(x.size) if t is None else np.asarray(t, float)
    measured, predicted = np.asarray(measured, float), np.asarray(predicted, float)
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    ax_t, ax_l = fig.subplots(1, 2, width_ratios=[1.6, 1])
    ax_t.plot(t, measured, lw=0.8, label="measured")
    ax_t.plot(t, predicted, lw=0.8, label="predicted")
    ax_t.plot(t, measured - predicted, lw=0.6, color="0.4", label="error")
    if split is not None:
        ax_t.axvline(t[split], color="k", ls="--", lw=0.8, label="fit | validation")
    ax_t.set_xlabel(xlabel)
    ax_t.set_ylabel(target_label)
    ax_t.legend(loc="upper left", fontsize=8)
    ax_l.plot(x, measured, lw=0.6, label="measured")
    ax_l.plot(x, predicted, lw=0.6, label="predicted")
    ax_l.set_xlabel(x_label)
    ax_l.set_ylabel(target_label)
    ax_l.legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
