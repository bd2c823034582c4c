"""hystcomp: model and compensate hysteresis in smart-material actuators.

Play and stop operators, Prandtl-Ishlinskii models (forward, stop form, analytical inverse),
identification by recursive weighted least squares, actuator simulators (a magnetic shape memory
alloy actuator by default), inverse-feedforward and hybrid PID control, and PSO tuning, after
Zhou et al., "Hybrid Control Method of MSMA Actuator Based on Inverse Prandtl-Ishlinskii Model",
J. Electr. Eng. Technol. 11(5), 2016.
"""

from ._version import __version__
from .errors import (ConfigError, DataFileError, HystcompError, InversionError, NotFittedError,
                     ShapeError, ValidationError)
from .models import PIModel, StopPIModel
from .operators import PlayOperator, PlayOperatorBank, StopOperator, StopOperatorBank, StopState

__all__ = [
    "__version__",
    "HystcompError", "ValidationError", "ShapeError", "InversionError", "NotFittedError",
    "DataFileError", "ConfigError",
    "PlayOperator", "PlayOperatorBank", "StopOperator", "StopOperatorBank", "StopState",
    "PIModel", "StopPIModel",
]
