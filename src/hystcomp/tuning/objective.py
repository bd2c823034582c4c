"""The tuning objective: controller parameters -> closed-loop tracking MSE, vectorised over
particles."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["closed_loop_objective"]


def closed_loop_objective(plant: Any, controller_template: Any, reference: Any,
                          disturbance: Any = None, *, start: int = 0,
                          common_noise: bool = True, criterion: str = "mse",
                          **simulate_options: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The fitness of the paper's PID tuning as an objective vectorised over particles.

    .. math::

        J(K_p, K_i, K_d) = \\frac{1}{N - k_0} \\sum_{k = k_0}^{N - 1}
                           \\bigl(r(k) - y(k; K_p, K_i, K_d)\\bigr)^2

    the mean squared tracking error of the closed loop over ``k >= start`` (Zhou et al. 2016,
    section 2.4.2: the particles' fitness is the tracking error of the hybrid control;
    THEORY.md section 6). ``inf`` for a particle whose loop diverges.

    Parameters
    ----------
    plant : Plant
        A :class:`~hystcomp.plants.CompiledPlant` (e.g. ``MSMAActuator``) runs compiled.
    controller_template : controller
        Any controller with tunable parameters (``controller.tunable``; PID and hybrid:
        ``("kp", "ki", "kd")``); they are replaced by each particle's position.
    reference, disturbance
        As in :func:`hystcomp.simulate.simulate_batch`.
    start : int, default 0
        First sample of the MSE window.
    criterion : {"mse", "max"}, default "mse"
        ``"max"``: the cost is :math:`\max_{k \ge k_0} |r(k) - y(k)|` instead (the numerator
        of the paper's error rate; the signals are kept for it).
    common_noise : bool, default True
        Rewind the plant's noise generator to its state at this call before every evaluation,
        so that every particle of every iteration sees the same measurement-noise realisation
        (common random numbers): the cost is then a deterministic function of the gains, and
        a personal or global best cannot be a lucky noise draw. ``False`` draws fresh noise
        at each evaluation (shared by the particles of that evaluation).
    **simulate_options
        ``sample_time``, ``initial_measurement``, ``divergence_bound`` of ``simulate_batch``.

    Returns
    -------
    callable
        ``f(positions (m, d)) -> costs (m,)`` with ``d = len(controller_template.tunable)``:
        one :func:`~hystcomp.simulate.simulate_batch` per evaluation, prepared once
        (:func:`~hystcomp.simulate.prepared_batch`: inputs checked and kernels built at this
        call, so later changes to ``plant`` or ``controller_template`` are not seen), so every
        particle of an iteration runs in one compiled call. Its
        attribute ``noise_state`` is the generator state it rewinds to (None without
        ``common_noise``), so a separate ``simulate`` can reproduce a cost exactly.

    Examples
    --------
    >>> from hystcomp.tuning import closed_loop_objective, crossover_pso  # doctest: +SKIP
    >>> f = closed_loop_objective(plant, template, reference)              # doctest: +SKIP
    >>> crossover_pso(f, [0.3, 200.0, 0.0], [(0, 2), (0, 2000), (0, 2e-3)])  # doctest: +SKIP
    """
    from ..errors import ValidationError
    from ..simulate import prepared_batch

    if criterion not in ("mse", "max"):
        raise ValidationError("criterion of closed_loop_objective must be 'mse' or 'max'; got "
                              f"{criterion!r}")

    rng = getattr(plant, "rng", None)
    rewind = rng.bit_generator.state if common_noise and rng is not None else None
    # Checks everything and builds the kernels once (the feedforward over the reference
    # included); each evaluation then runs the loops only.
    run = prepared_batch(plant, controller_template, reference, disturbance, start=start,
                         **simulate_options)
    ref = np.asarray(getattr(reference, "values", reference), dtype=np.float64)

    def objective(positions: np.ndarray) -> np.ndarray:
        if rewind is not None:
            rng.bit_generator.state = rewind
        if criterion == "max":
            result = run(positions, return_signals=True)
            costs = np.max(np.abs(ref[start:] - result.y[:, start:]), axis=1)
        else:
            result = run(positions)
            costs = np.array(result.mse, dtype=np.float64)
        costs[result.diverged] = np.inf
        return costs

    # One validating call up front, so a bad plant/template/reference fails here and not
    # inside the optimiser.
    objective(np.zeros((1, len(getattr(controller_template, "tunable", ())))))
    objective.noise_state = rewind
    return objective
