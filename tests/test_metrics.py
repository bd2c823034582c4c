"""Metrics against hand calculations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hystcomp import metrics as M
from hystcomp.errors import ShapeError, ValidationError

E = [0.0, 0.1, -0.2, 0.0]
R = [0.0, 1.0, 2.0, 1.0]


def test_values_by_hand():
    assert M.mse(E) == pytest.approx((0.01 + 0.04) / 4, abs=1e-16)
    assert M.rmse(E) == pytest.approx(math.sqrt(0.0125), abs=1e-16)
    assert M.mae(E) == pytest.approx(0.3 / 4, abs=1e-16)
    assert M.max_abs_error(E) == pytest.approx(0.2, abs=1e-16)
    assert M.error_rate_percent(E, R) == pytest.approx(10.0, abs=1e-12)   # 100*0.2/2
    assert M.nrmse_percent(E, R) == pytest.approx(100 * math.sqrt(0.0125) / 2, abs=1e-12)


def test_window_skips_the_start():
    # window k >= 2: e = [-0.2, 0], r = [2, 1] -> range 1
    assert M.mse(E, start=2) == pytest.approx(0.02, abs=1e-16)
    assert M.error_rate_percent(E, R, start=2) == pytest.approx(20.0, abs=1e-12)
    m = M.tracking_metrics(E, R, start=2)
    assert set(m) == {"error_rate_percent", "mse", "rmse", "mae", "max_abs_error",
                      "nrmse_percent"}
    assert m["mae"] == pytest.approx(0.1, abs=1e-16)


def test_bad_arguments():
    with pytest.raises(ShapeError, match="e and reference of error_rate_percent"):
        M.error_rate_percent([0.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(ValidationError, match="must not be constant"):
        M.nrmse_percent([0.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValidationError, match="start of mse must be <= 3; got 4"):
        M.mse(E, start=4)
    with pytest.raises(ValidationError, match="e of mae must be finite"):
        M.mae([0.0, np.nan])
