"""Actuator simulators (plants): the Plant protocol and the built-in hysteresis plants."""

from .base import CompiledPlant, Plant, PlantKernel

__all__ = ["Plant", "CompiledPlant", "PlantKernel"]
