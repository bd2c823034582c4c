"""Identification: estimator objects (recursive weighted least squares, its exact batch form,
bounded and linearly constrained least squares), PI-model fits, fits of the PI model with
creep, the rate-dependent PI, the Hammerstein model, the hysteretic oscillator, the PI with a
polynomial output map, the modified PI, generalized PI, Preisach and KP families, model
selection, and the operators' state a record starts from (a warm-up, or a history estimated
from the record)."""

from .creep import fit_pi_creep
from .cross_validation import FamilySelection, select_family
from .estimators import BoundedLS, ConstrainedLS, check_regression
from .families import fit_generalized_pi, fit_kp, fit_modified_pi, fit_preisach
from .hammerstein import fit_hammerstein, fit_static_hammerstein
from .history import estimate_history, history_state
from .oscillator import fit_duhem_oscillator, fit_hysteretic_oscillator
from .fit import FitResult, fit_inverse_pi, fit_model, fit_pi, threshold_grid
from .pi_poly import fit_pi_poly
from .rate_pi import fit_rate_pi
from .rwls import RWLS
from .selection import ModelSelection, select_model

__all__ = ["RWLS", "BoundedLS", "ConstrainedLS", "check_regression", "FitResult", "fit_model",
           "fit_pi", "fit_inverse_pi", "threshold_grid", "fit_pi_creep", "fit_rate_pi",
           "fit_hammerstein", "fit_static_hammerstein", "fit_hysteretic_oscillator",
           "fit_duhem_oscillator", "fit_pi_poly",
           "fit_modified_pi", "fit_generalized_pi", "fit_preisach", "fit_kp",
           "ModelSelection", "select_model", "FamilySelection", "select_family",
           "history_state", "estimate_history"]
