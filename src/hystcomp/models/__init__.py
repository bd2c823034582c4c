"""Hysteresis models: classical PI (play and stop form), modified PI, generalized PI, Preisach
and KP, and the monotone bisection inverse."""

from .bisection import BisectionInverse
from .generalized_pi import GeneralizedPIInverse, GeneralizedPIModel, tanh_envelope
from .modified_pi import DeadZoneSuperposition, ModifiedPIInverse, ModifiedPIModel
from .pi import PIModel
from .preisach import KPModel, PreisachModel, hysteron_grid
from .stop_pi import StopPIModel
from .stream import ModelStream

__all__ = ["PIModel", "StopPIModel", "DeadZoneSuperposition", "ModifiedPIModel",
           "ModifiedPIInverse", "GeneralizedPIModel", "GeneralizedPIInverse", "tanh_envelope",
           "KPModel", "PreisachModel", "hysteron_grid", "BisectionInverse", "ModelStream"]
