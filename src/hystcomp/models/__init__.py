"""Hysteresis models: the classical Prandtl-Ishlinskii model in play and stop form."""

from .pi import PIModel
from .stop_pi import StopPIModel

__all__ = ["PIModel", "StopPIModel"]
