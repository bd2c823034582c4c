"""The MSMA study's building blocks from a configuration (the shipped ``default.toml`` or a
validated override): plant, identified inverse, reference, interference, hybrid controller and
gain bounds. The reproduction pipeline and the MSMA tuning problem both build from here, so the
two cannot drift apart.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control import PID, HybridController
from ..datasets import Dataset
from ..experiments import identification_excitation, identify_inverse, record
from ..identification import FitResult
from ..plants import MSMAActuator
from ..signals import Disturbance, Signal, one_sided_sinusoid, random_interference

__all__ = ["make_plant", "identify", "fit_inverse", "make_reference", "make_interference",
           "make_hybrid", "gain_bounds"]

#: Natural frequency of the mechanical mode when ``plant.mechanics`` is on (Hz).
MECHANICS_FREQUENCY = 400.0


def make_plant(cfg: dict[str, Any], noise_seed: int) -> MSMAActuator:
    """The default MSMA actuator with the ``[plant]`` settings and a seeded sensor noise."""
    p = cfg["plant"]
    return MSMAActuator(sample_time=p["sample_time"], noise_rms=p["noise_rms"],
                        coil_time_constant=p["coil_time_constant"] or None,
                        natural_frequency=MECHANICS_FREQUENCY if p["mechanics"] else None,
                        seed=noise_seed)


def identify(cfg: dict[str, Any], plant) -> tuple[Dataset, FitResult]:
    """Run the ``[identification]`` experiment on ``plant`` and fit the inverse to its I/O data."""
    ic = cfg["identification"]
    excitation = identification_excitation(plant.input_range, cfg["plant"]["sample_time"],
                                           frequency=ic["excitation_frequency"],
                                           periods=ic["excitation_periods"],
                                           floor=ic["excitation_floor"])
    data = record(plant, excitation)
    return data, fit_inverse(cfg, data)


def fit_inverse(cfg: dict[str, Any], data: Dataset) -> FitResult:
    """The paper's direct inverse fitted to ``data`` with the ``[identification]`` settings."""
    ic = cfg["identification"]
    return identify_inverse(data, n_operators=ic["n_operators"], method=ic["method"],
                            solver=ic["solver"], monotone=ic["monotone"],
                            forgetting_factor=ic["forgetting_factor"],
                            initial_covariance=ic["initial_covariance"])


def make_reference(cfg: dict[str, Any]) -> Signal:
    """The ``[reference]`` one-sided sinusoid, exactly ``reference.samples`` long."""
    rc, ts = cfg["reference"], cfg["plant"]["sample_time"]
    n = rc["samples"]
    ref = one_sided_sinusoid(rc["amplitude"], rc["frequency"], ts, n * ts, offset=rc["offset"])
    return Signal(ref.t[:n], ref.values[:n])


def make_interference(cfg: dict[str, Any], seed: int) -> Disturbance:
    """The ``[interference]`` random output interference over the reference's length."""
    ic, ts, n = cfg["interference"], cfg["plant"]["sample_time"], cfg["reference"]["samples"]
    d = random_interference(ic["amplitude"], ts, n * ts, hold_time=ic["hold_time"], seed=seed)
    return Disturbance(d.t[:n], d.values[:n], d.entry)


def make_hybrid(cfg: dict[str, Any], inverse, gains, input_range) -> HybridController:
    """u = sat(PI^-1[yd] + PID) with the given [Kp, Ki, Kd], saturated at the plant's range."""
    u_min, u_max = input_range
    pid = PID(*gains, cfg["plant"]["sample_time"], form=cfg["pid"]["form"], u_min=u_min,
              u_max=u_max)
    return HybridController(inverse, pid, u_min=u_min, u_max=u_max)


def gain_bounds(cfg: dict[str, Any]) -> np.ndarray:
    """The ``[tuning]`` bounds as (low, high) pairs, shape (3, 2)."""
    return np.column_stack([cfg["tuning"]["bounds_low"], cfg["tuning"]["bounds_high"]])
