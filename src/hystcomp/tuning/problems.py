"""The MSMA hybrid-control tuning problem used by the CLI, the benchmark and the comparison.

Plant :class:`~hystcomp.plants.MSMAActuator` (input 0..0.7 T, output mm, 1 µm measurement
noise, Ts = 1e-4 s), an inverse stop-PI model identified from the plant's own input/output data
(:func:`hystcomp.experiments.identify_inverse`), the hybrid controller
u = sat(PI^-1[yd] + PID, 0, 0.7 T) (Zhou et al. 2016, Fig. 5), a 1 Hz one-sided sine reference
0.05..0.95 mm and optionally the paper's random output interference (0.02 mm).

Hand tuning (the baseline): the paper's gains (0.01, 0.001, 0.02) are in unknown units and, with
this PID form (Ki Ts sum e, Kd/Ts de) at Ts = 1e-4 s, give ~90 % error rate (Kd/Ts = 200 T/mm
amplifies the noise), so the baseline is our own hand tuning of a PI on the noise-free-
interference loop, MSE in mm^2: (Kp, Ki, Kd) = (0.1, 100, 0) 1.9e-4,
(0.3, 200, 0) 1.2e-4, (0.5, 500, 0) 7.7e-5, (1, 1000, 0) 1.1e-4, (0.3, 1000, 0) 3.3e-4,
(1, 2000, 0) 1.6e-2 (limit cycle), (0.3, 200, 1e-3) 4.3e-5, paper's literal gains 2.3e-1.
We keep the conservative PI Kp = 0.3 T/mm,
Ki = 200 T/(mm s), Kd = 0 (a hand tuner's choice with margin rather than the edge). Bounds:
Kp in [0, 2] T/mm, Ki in [0, 2000] T/(mm s), Kd in [0, 2e-3] T s/mm (Kd/Ts <= 20 T/mm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["MSMATuningProblem", "msma_tuning_problem", "HAND_GAINS", "GAIN_BOUNDS"]

SAMPLE_TIME = 1e-4
#: Hand-tuned [Kp, Ki, Kd] in T/mm, T/(mm s), T s/mm (see the module docstring).
HAND_GAINS = (0.3, 200.0, 0.0)
#: (low, high) per gain.
GAIN_BOUNDS = ((0.0, 2.0), (0.0, 2000.0), (0.0, 2e-3))


@dataclass(frozen=True)
class MSMATuningProblem:
    """Everything a tuner needs: the loop pieces, the objective, the start and the bounds."""

    plant: Any
    inverse_model: Any
    template: Any
    reference: Any
    disturbance: Any
    objective: Any
    hand_gains: tuple[float, float, float] = HAND_GAINS
    bounds: tuple[tuple[float, float], ...] = GAIN_BOUNDS


def msma_tuning_problem(inverse_model: Any = None, *, duration: float = 1.0,
                        disturbance_amplitude: float | None = None, disturbance_seed: int = 0,
                        plant_seed: int = 1, n_operators: int = 2000) -> MSMATuningProblem:
    """Build the MSMA tuning problem of the module docstring.

    Parameters
    ----------
    inverse_model : StopPIModel or PIModel, optional
        Inverse model (displacement -> field). Identified on the fly from an excitation run of
        the plant (:func:`hystcomp.experiments.identification_excitation`) when omitted.
    duration : float, default 1.0
        Reference length in seconds (1 s = 10,000 samples, the paper's setting).
    disturbance_amplitude : float, optional
        Maximum amplitude (mm) of :func:`hystcomp.signals.random_interference` added to the
        output; none when omitted (the paper uses 0.02 mm).
    disturbance_seed, plant_seed : int
        Seeds of the interference and of the plant's measurement noise.
    n_operators : int, default 2000
        Stop operators of the identified inverse (only without ``inverse_model``).
    """
    from ..control import PID, HybridController
    from ..experiments import identification_excitation, identify_inverse, record
    from ..plants import MSMAActuator
    from ..signals import one_sided_sinusoid, random_interference
    from .objective import closed_loop_objective

    plant = MSMAActuator(seed=plant_seed)
    if inverse_model is None:
        data = record(plant, identification_excitation(plant.input_range, SAMPLE_TIME))
        inverse_model = identify_inverse(data, n_operators=n_operators,
                                         solver="seminormal").model
    reference = one_sided_sinusoid(0.45, 1.0, SAMPLE_TIME, duration, offset=0.5)
    disturbance = None
    if disturbance_amplitude is not None:
        disturbance = random_interference(disturbance_amplitude, SAMPLE_TIME, duration,
                                          seed=disturbance_seed)
    lo, hi = plant.input_range
    template = HybridController(inverse_model, PID(*HAND_GAINS, SAMPLE_TIME), u_min=lo,
                                u_max=hi)
    objective = closed_loop_objective(plant, template, reference, disturbance)
    return MSMATuningProblem(plant=plant, inverse_model=inverse_model, template=template,
                             reference=reference, disturbance=disturbance, objective=objective)
