"""Generic compiled drivers for plant kernels (see :mod:`hystcomp.plants.base`)."""

from __future__ import annotations

import numba as nb


@nb.njit(cache=True)
def simulate_kernel(step, params, state, u, y):
    """y[k] = step(u[k], params, state) for every k; ``state`` is updated in place."""
    for k in range(u.size):
        y[k] = step(u[k], params, state)
