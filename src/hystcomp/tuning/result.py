"""The result of a swarm search: :class:`TuningResult`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..display import RichDisplay

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["TuningResult"]


@dataclass(frozen=True, eq=False)
class TuningResult(RichDisplay):
    """Outcome of :func:`~hystcomp.tuning.crossover_pso` or :func:`~hystcomp.tuning.pso`.

    Shown in Jupyter as a summary table and the convergence plot.

    Modelled on :class:`scipy.optimize.OptimizeResult` as returned by
    :func:`scipy.optimize.differential_evolution`.

    Attributes
    ----------
    x : ndarray, shape (d,)
        Best position found (for PID tuning the gains ``[Kp, Ki, Kd]``).
    fun : float
        Cost at ``x`` (``inf`` when no evaluated particle had a finite cost).
    nit : int
        Number of completed iterations (the initial evaluation is iteration 0 and not counted).
    nfev : int
        Number of particle evaluations, i.e. the total number of rows passed to the objective.
    best_history : ndarray, shape (nit + 1,)
        Best cost found so far, after the initialisation (entry 0) and after each iteration.
        Non-increasing.
    mean_history : ndarray, shape (nit + 1,)
        Mean of the finite costs of the swarm's current positions after the initialisation and
        after each iteration; ``nan`` where no particle had a finite cost.
    positions : ndarray, shape (n_particles, d)
        Final positions of the swarm.
    costs : ndarray, shape (n_particles,)
        Costs of ``positions`` (``nan`` returned by the objective is stored as ``inf``).
    method : str
        ``"crossover-pso"``, ``"pso"`` or ``"robust"``.
    success : bool
        True when the search ran to its iteration limit and found a finite cost (as in scipy,
        a stop requested by the callback is reported as ``success=False``).
    message : str
        Why the search stopped.
    """

    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    best_history: np.ndarray
    mean_history: np.ndarray
    positions: np.ndarray
    costs: np.ndarray
    method: str
    success: bool
    message: str

    def plot(self, ax: Any = None) -> Figure:
        """Convergence plot; see :func:`hystcomp.tuning.plotting.plot_convergence`."""
        from .plotting import plot_convergence

        return plot_convergence(self, ax=ax)
