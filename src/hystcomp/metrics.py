"""Tracking and fit metrics (THEORY.md section 7).

Every function takes the reference (or measurement) ``yd`` and the output (or prediction) ``y``
and evaluates the error :math:`e(k) = y_d(k) - y(k)` over the window ``k >= start``. Units:
``rmse``, ``mae`` and ``max_abs_error`` are in the unit of ``y``, ``mse`` in its square, the
percentages are relative to the range of ``yd`` over the window.
"""

from __future__ import annotations

import numpy as np

from ._validation import as_int, as_signal, check_same_length
from .errors import ValidationError

__all__ = ["mse", "rmse", "mae", "max_abs_error", "nrmse_percent", "error_rate_percent",
           "fit_metrics"]


def _window(yd, y, start: int, owner: str) -> tuple[np.ndarray, np.ndarray]:
    a = as_signal(yd, "yd", owner)
    b = as_signal(y, "y", owner)
    check_same_length(a, "yd", b, "y", owner)
    s = as_int(start, "start", owner, low=0, high=a.size - 1)
    return a[s:], b[s:]


def _range(yd: np.ndarray, owner: str) -> float:
    span = float(np.max(yd) - np.min(yd))
    if not span > 0:
        raise ValidationError(f"yd of {owner} must not be constant over the evaluation window "
                              f"(the percentage is relative to its range); got range {span!r}")
    return span


def mse(yd, y, start: int = 0) -> float:
    """Mean squared error :math:`\\frac{1}{N}\\sum_k e(k)^2`."""
    a, b = _window(yd, y, start, "mse")
    return float(np.mean((a - b) ** 2))


def rmse(yd, y, start: int = 0) -> float:
    """Root mean squared error :math:`\\sqrt{\\frac{1}{N}\\sum_k e(k)^2}`."""
    a, b = _window(yd, y, start, "rmse")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def mae(yd, y, start: int = 0) -> float:
    """Mean absolute error :math:`\\frac{1}{N}\\sum_k |e(k)|`."""
    a, b = _window(yd, y, start, "mae")
    return float(np.mean(np.abs(a - b)))


def max_abs_error(yd, y, start: int = 0) -> float:
    """Maximum absolute error :math:`\\max_k |e(k)|`."""
    a, b = _window(yd, y, start, "max_abs_error")
    return float(np.max(np.abs(a - b)))


def nrmse_percent(yd, y, start: int = 0) -> float:
    """Normalised RMSE :math:`100\\,\\mathrm{RMSE} / (\\max y_d - \\min y_d)` in percent."""
    a, b = _window(yd, y, start, "nrmse_percent")
    return 100.0 * float(np.sqrt(np.mean((a - b) ** 2))) / _range(a, "nrmse_percent")


def error_rate_percent(yd, y, start: int = 0) -> float:
    """The paper's error rate :math:`100\\,\\max_k|e(k)| / (\\max y_d - \\min y_d)` in percent.

    Zhou et al. 2016 do not state the denominator; the range of the reference is used
    (THEORY.md section 7).
    """
    a, b = _window(yd, y, start, "error_rate_percent")
    return 100.0 * float(np.max(np.abs(a - b))) / _range(a, "error_rate_percent")


def fit_metrics(yd, y, start: int = 0) -> dict[str, float]:
    """``{"rmse", "nrmse_percent", "max_abs_error"}`` of a fit over ``k >= start``."""
    return {"rmse": rmse(yd, y, start), "nrmse_percent": nrmse_percent(yd, y, start),
            "max_abs_error": max_abs_error(yd, y, start)}
