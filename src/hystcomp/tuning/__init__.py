"""Tuning by particle swarm optimisation: the paper's crossover PSO, the classical PSO and a
robust global mode (:func:`robust`: restarted PSO over the log-warped bounds, then a polish).

Both take an objective vectorised over particles, ``f(positions (m, d)) -> costs (m,)``
(for PID tuning the batched closed-loop tracking MSE, ``inf`` for diverging particles), bounds as
``(low, high)`` pairs, and return a :class:`TuningResult`.
"""

from ._swarm import evaluate_gains
from .crossover_pso import crossover_pso
from .inverse_loop import INVERSE_LOOP_BOUNDS, tune_inverse_loop
from .objective import closed_loop_objective
from .plotting import plot_convergence
from .pso import pso
from .result import TuningResult
from .robust import robust

__all__ = ["crossover_pso", "pso", "robust", "evaluate_gains", "TuningResult", "plot_convergence",
           "closed_loop_objective", "tune_inverse_loop", "INVERSE_LOOP_BOUNDS"]
