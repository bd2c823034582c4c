"""A plant written outside the library: a backlash (play of width 2 b) behind a first-order lag.

.. math:: z(k) = \\max(v - b, \\min(v + b, z(k-1))),\\quad
          x(k) = a\\,x(k-1) + (1 - a)\\,z(k),\\quad a = e^{-T_s/\\tau},\\quad y = g\\,x

with ``v = sat(u)``. It subclasses :class:`hystcomp.plants.CompiledPlant` (stepping, batch
simulation and measurement noise come with it) and owns its sample time.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hystcomp.contract import Kernel
from hystcomp.plants import CompiledPlant


@nb.njit(cache=False)
def backlash_lag_step(u, params, state):
    b, a, g, lo, hi = params
    v = min(hi, max(lo, u))
    state[0] = max(v - b, min(v + b, state[0]))
    state[1] = a * state[1] + (1.0 - a) * state[0]
    return g * state[1]


class BacklashLagPlant(CompiledPlant):
    input_unit = "V"
    output_unit = "um"

    def __init__(self, backlash=0.05, time_constant=5e-3, gain=2.0, sample_time=1e-3,
                 input_range=(-1.0, 1.0), noise_rms=0.0, seed=None):
        self.backlash, self.time_constant, self.gain = backlash, time_constant, gain
        self.input_range = input_range
        super().__init__(noise_rms, seed, sample_time)

    def kernel(self) -> Kernel:
        a = math.exp(-self.sample_time / self.time_constant)
        return Kernel(backlash_lag_step, (self.backlash, a, self.gain, *self.input_range),
                      np.zeros(2))
