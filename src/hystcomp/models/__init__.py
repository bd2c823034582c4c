"""Hysteresis models: classical PI (play and stop form), PI with creep, rate-dependent PI,
the Hammerstein model (PI then linear dynamics), the PI with a polynomial output map, modified
PI, generalized PI, Preisach and KP, the hysteretic oscillators (a restoring force that is a
PI or an odd polynomial of one, or a Duhem operator, inside a mass-spring-damper), and the
monotone bisection inverse."""

from .bisection import BisectionInverse
from .creep import PICreepInverse, PICreepModel, creep_rate_grid
from .hammerstein import (HammersteinInverse, HammersteinModel, StaticHammersteinInverse,
                          StaticHammersteinModel, unit_gain_numerator)
from .generalized_pi import GeneralizedPIInverse, GeneralizedPIModel, tanh_envelope
from .oscillator import DuhemOscillatorModel, HystereticOscillatorModel
from .modified_pi import DeadZoneSuperposition, ModifiedPIInverse, ModifiedPIModel
from .pi import PIModel
from .pi_poly import PIPolyInverse, PIPolyModel
from .rate_pi import RatePIInverse, RatePIModel
from .preisach import KPModel, PreisachModel, hysteron_grid
from .stop_pi import StopPIModel
from .stream import ModelStream

__all__ = ["PIModel", "StopPIModel", "PICreepModel", "PICreepInverse", "creep_rate_grid",
           "RatePIModel", "RatePIInverse", "HammersteinModel", "HammersteinInverse",
           "StaticHammersteinModel", "StaticHammersteinInverse",
           "unit_gain_numerator", "HystereticOscillatorModel", "DuhemOscillatorModel", "PIPolyModel", "PIPolyInverse", "DeadZoneSuperposition",
           "ModifiedPIModel",
           "ModifiedPIInverse", "GeneralizedPIModel", "GeneralizedPIInverse", "tanh_envelope",
           "KPModel", "PreisachModel", "hysteron_grid", "BisectionInverse", "ModelStream"]
