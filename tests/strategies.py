"""Hypothesis strategies for hysteresis tests: signals, thresholds and admissible PI models."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from hystcomp import PIModel


@st.composite
def signals(draw, min_size: int = 1, max_size: int = 300, scale: float = 2.0) -> np.ndarray:
    """Random-walk signals with occasional large jumps (reversals of every size)."""
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(min_size, max_size))
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=0.1 * scale, size=n)
    jumps = rng.random(n) < 0.05
    steps[jumps] = rng.normal(scale=2 * scale, size=int(jumps.sum()))
    return np.cumsum(steps)


@st.composite
def threshold_grids(draw, max_n: int = 40) -> np.ndarray:
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, max_n))
    rng = np.random.default_rng(seed)
    r = np.cumsum(rng.uniform(0.01, 0.3, size=n))
    if draw(st.booleans()):
        r = r - r[0]  # include the identity operator r = 0
    return r


@st.composite
def admissible_pi_models(draw, max_n: int = 30, offset: bool = True) -> PIModel:
    """Invertible PI models: p0 > 0 and cumulative slopes P_i > 0, some weights negative."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    r = draw(threshold_grids(max_n=max_n))
    n = r.size
    p0 = rng.uniform(0.2, 2.0)
    p = rng.uniform(-0.3, 0.6, size=n)
    # Keep every cumulative slope at least 5 % of p0 by lifting the weights where needed.
    slopes = p0 + np.cumsum(p)
    floor = 0.05 * p0
    for i in range(n):
        if slopes[i] < floor:
            p[i] += floor - slopes[i]
            slopes = p0 + np.cumsum(p)
    c = rng.uniform(-1, 1) if offset else 0.0
    return PIModel(p0, r, p, c)
