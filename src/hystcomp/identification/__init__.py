"""Identification: recursive weighted least squares, its exact batch form, PI-model fits."""

from .fit import FitResult, fit_inverse_pi, fit_pi, threshold_grid
from .rwls import RWLS

__all__ = ["RWLS", "FitResult", "fit_pi", "fit_inverse_pi", "threshold_grid"]
