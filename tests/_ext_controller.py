"""A controller written outside the library: PI feedback plus a static-gain feedforward.

.. math:: u(k) = \\mathrm{sat}\\bigl(r(k)/g + K_p e(k) + I(k)\\bigr),\\quad
          I(k) = I(k-1) + K_i T_s e(k),\\quad e = r - y

It follows the controller contract of :mod:`hystcomp.contract` (``kernel()``, ``tunable``,
``with_params``, ``sample_time``, ``reset``/``step``) and nothing else of the library.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from hystcomp.contract import Kernel


@nb.njit(cache=False)
def pi_static_ff_step(r, y, params, state):
    theta, fixed = params
    ts, inv_gain, lo, hi = fixed[0], fixed[1], fixed[2], fixed[3]
    e = r - y
    state[0] += theta[1] * ts * e
    return min(hi, max(lo, inv_gain * r + theta[0] * e + state[0]))


class PIStaticFeedforward:
    tunable = ("kp", "ki")
    open_loop = False

    def __init__(self, kp, ki, sample_time, static_gain, u_min=-np.inf, u_max=np.inf):
        self.kp, self.ki = float(kp), float(ki)
        self.sample_time, self.static_gain = float(sample_time), float(static_gain)
        self.u_min, self.u_max = float(u_min), float(u_max)
        self.reset()

    def kernel(self) -> Kernel:
        fixed = np.array([self.sample_time, 1.0 / self.static_gain, self.u_min, self.u_max])
        return Kernel(pi_static_ff_step, (np.array([self.kp, self.ki]), fixed), np.zeros(1))

    def with_params(self, theta):
        kp, ki = theta
        return PIStaticFeedforward(kp, ki, self.sample_time, self.static_gain, self.u_min,
                                   self.u_max)

    def reset(self):
        self._k = self.kernel()
        self._state = self._k.fresh_state()

    def step(self, r, y):
        return self._k.step(float(r), float(y), self._k.params, self._state)
