"""hystcomp: model and compensate hysteresis in smart-material actuators.

Play and stop operators, Prandtl-Ishlinskii models (forward, stop form, analytical inverse),
identification by recursive weighted least squares, actuator simulators (a magnetic shape memory
alloy actuator by default), inverse-feedforward and hybrid PID control, and PSO tuning, after
Zhou et al., "Hybrid Control Method of MSMA Actuator Based on Inverse Prandtl-Ishlinskii Model",
J. Electr. Eng. Technol. 11(5), 2016.
"""

from . import metrics, signals
from ._version import __version__
from .control import PID, HybridController, InverseFeedforward
from .datasets import Dataset, load_csv, load_npz
from .errors import (ConfigError, DataFileError, HystcompError, InversionError, NotFittedError,
                     ShapeError, ValidationError)
from .identification import RWLS, FitResult, fit_inverse_pi, fit_pi, threshold_grid
from .model_io import load_model, save_model
from .models import PIModel, StopPIModel
from .operators import PlayOperator, PlayOperatorBank, StopOperator, StopOperatorBank, StopState
from .plants import (BoucWenPlant, CompiledPlant, HammersteinPlant, KPPlant, LinearDynamics,
                     MSMAActuator, PIPlant, Plant, PreisachPlant)
from .simulate import BatchSimulationResult, SimulationResult, simulate, simulate_batch
from .tuning import TuningResult, crossover_pso, evaluate_gains, pso
from .studies import sweep

__all__ = [
    "__version__", "metrics", "signals",
    "HystcompError", "ValidationError", "ShapeError", "InversionError", "NotFittedError",
    "DataFileError", "ConfigError",
    "PlayOperator", "PlayOperatorBank", "StopOperator", "StopOperatorBank", "StopState",
    "PIModel", "StopPIModel",
    "RWLS", "FitResult", "fit_pi", "fit_inverse_pi", "threshold_grid",
    "Dataset", "load_csv", "load_npz", "save_model", "load_model",
    "Plant", "CompiledPlant", "MSMAActuator", "KPPlant", "PreisachPlant", "PIPlant",
    "BoucWenPlant", "HammersteinPlant", "LinearDynamics",
    "InverseFeedforward", "PID", "HybridController",
    "simulate", "simulate_batch", "SimulationResult", "BatchSimulationResult",
    "crossover_pso", "pso", "evaluate_gains", "TuningResult",
    "sweep",
]
