"""Identification: estimator objects (recursive weighted least squares, its exact batch form,
bounded and linearly constrained least squares) and model fits."""

from .estimators import BoundedLS, ConstrainedLS, check_regression
from .fit import FitResult, fit_inverse_pi, fit_model, fit_pi, threshold_grid
from .rwls import RWLS

__all__ = ["RWLS", "BoundedLS", "ConstrainedLS", "check_regression", "FitResult", "fit_model",
           "fit_pi", "fit_inverse_pi", "threshold_grid"]
