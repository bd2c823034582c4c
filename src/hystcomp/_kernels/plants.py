"""Compiled plant kernels and their generic driver (see :mod:`hystcomp.plants.base`).

Every ``*_step(u, params, state) -> y`` saturates ``u`` to the input range carried in
``params``, updates ``state`` (flat float64) in place and returns the noise-free output.
No fastmath here: the same kernel is called from the batch driver, from single steps and from
other compiled loops, and all of them must agree bitwise.
"""

from __future__ import annotations

import warnings

import numba as nb
import numpy as np
from numba.core.errors import NumbaExperimentalFeatureWarning

from .operators import play_sum_step

# ``chain_step`` receives the inner plant's step function inside its ``params`` tuple (numba's
# first-class function support); numba flags that as experimental at compile time. The feature
# is exercised by the test-suite (composed kernel == hand-composed reference, bitwise).
warnings.filterwarnings("ignore", message="First-class function type feature is experimental",
                        category=NumbaExperimentalFeatureWarning)


# Functions that take a step *function* as an argument are not cached: numba cannot look such
# signatures up in its cache, so ``cache=True`` would recompile anyway and add a new cache file
# on every run. The step kernels themselves are cached.
@nb.njit(cache=False)
def simulate_kernel(step, params, state, u, y):
    """y[k] = step(u[k], params, state) for every k; ``state`` is updated in place."""
    for k in range(u.size):
        y[k] = step(u[k], params, state)


@nb.njit(cache=True, inline="always")
def saturate(u, low, high):
    """Clip ``u`` to ``[low, high]``."""
    return min(high, max(low, u))


# -- hysteresis kernels ----------------------------------------------------------------------
@nb.njit(cache=True)
def kp_step(u, params, state):
    """Krasnosel'skii-Pokrovskii superposition of ramp hysterons.

    xi_i(k) = max(L_i(u), min(U_i(u), xi_i(k-1))),  L_i = clip((u - alpha_i)/a, 0, 1),
    U_i = clip((u - beta_i + a)/a, 0, 1);  y = linear*u + sum_i w_i xi_i + offset.
    ``params = (alpha_scaled, beta_scaled, weights, inv_a, linear, offset, low, high)`` with
    alpha_scaled = alpha/a and beta_scaled = beta/a - 1 precomputed.
    """
    alpha_s, beta_s, w, inv_a, linear, offset, low, high = params
    u = saturate(u, low, high)
    us = u * inv_a
    # Four partial sums in a fixed order: breaks the add-latency chain without fastmath, and
    # stays deterministic (every caller runs this same code).
    a0 = a1 = a2 = a3 = 0.0
    n = w.size
    n4 = n - n % 4
    for i in range(0, n4, 4):
        x0 = _kp_hysteron(us, alpha_s[i], beta_s[i], state[i])
        x1 = _kp_hysteron(us, alpha_s[i + 1], beta_s[i + 1], state[i + 1])
        x2 = _kp_hysteron(us, alpha_s[i + 2], beta_s[i + 2], state[i + 2])
        x3 = _kp_hysteron(us, alpha_s[i + 3], beta_s[i + 3], state[i + 3])
        state[i] = x0
        state[i + 1] = x1
        state[i + 2] = x2
        state[i + 3] = x3
        a0 += w[i] * x0
        a1 += w[i + 1] * x1
        a2 += w[i + 2] * x2
        a3 += w[i + 3] * x3
    for i in range(n4, n):
        x = _kp_hysteron(us, alpha_s[i], beta_s[i], state[i])
        state[i] = x
        a0 += w[i] * x
    return linear * u + ((a0 + a1) + (a2 + a3)) + offset


@nb.njit(cache=True, inline="always")
def _kp_hysteron(us, alpha_s, beta_s, x_prev):
    """One ramp hysteron on the scaled input us = u/a."""
    lo = min(1.0, max(0.0, us - alpha_s))
    hi = min(1.0, max(0.0, us - beta_s))
    return max(lo, min(hi, x_prev))


@nb.njit(cache=True)
def preisach_step(u, params, state):
    """Preisach superposition of relays: up (1) when u >= alpha_i, down (0) when u <= beta_i.

    ``params = (alpha, beta, weights, linear, offset, low, high)``.
    """
    alpha, beta, w, linear, offset, low, high = params
    u = saturate(u, low, high)
    acc = 0.0
    for i in range(w.size):
        if u >= alpha[i]:
            state[i] = 1.0
        elif u <= beta[i]:
            state[i] = 0.0
        acc += w[i] * state[i]
    return linear * u + acc + offset


@nb.njit(cache=True)
def pi_step(u, params, state):
    """Classical PI model, play form: y = p0*u + sum_i p_i F_{r_i}[u] + c.

    ``params = (thresholds, weights, p0, offset, low, high)``; ``state`` = play outputs.
    """
    r, w, p0, offset, low, high = params
    return play_sum_step(saturate(u, low, high), r, w, p0, offset, state)


@nb.njit(cache=True, inline="always")
def _bouc_wen_slope(h, direction, ad, beta, gamma, n):
    """dh/du = alpha*d - (beta*sign(du)*|h|^(n-1)*h + gamma*|h|^n)."""
    ah = abs(h) ** n
    return ad - (beta * direction * np.sign(h) + gamma) * ah


@nb.njit(cache=True)
def bouc_wen_step(u, params, state):
    """Rate-independent Bouc-Wen model y = d*u - h, integrated in the input variable.

    dh/du = alpha*d - beta*sign(du)*|h|^(n-1)*h - gamma*|h|^n, classical RK4 over ``substeps``
    equal sub-increments of du = u(k) - u(k-1). ``state = [h, u_prev]``,
    ``params = (d, alpha, beta, gamma, n, substeps, low, high)``.
    """
    d, alpha, beta, gamma, n, substeps, low, high = params
    u = saturate(u, low, high)
    du = u - state[1]
    direction = np.sign(du)
    hstep = du / substeps
    h = state[0]
    ad = alpha * d
    for _ in range(substeps):
        k1 = _bouc_wen_slope(h, direction, ad, beta, gamma, n)
        k2 = _bouc_wen_slope(h + 0.5 * hstep * k1, direction, ad, beta, gamma, n)
        k3 = _bouc_wen_slope(h + 0.5 * hstep * k2, direction, ad, beta, gamma, n)
        k4 = _bouc_wen_slope(h + hstep * k3, direction, ad, beta, gamma, n)
        h += hstep * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    state[0] = h
    state[1] = u
    return d * u - h


# -- linear dynamics and composition ------------------------------------------------------------
@nb.njit(cache=True)
def lti_step(v, a, b, c, d, s):
    """Discrete SISO state space, output at the end of the sample: s <- A s + B v; y = C s + D v.

    Orders 0, 1 and 2 (all the built-in dynamics) update without allocating.
    """
    m = b.size
    if m == 0:
        return d * v
    if m == 1:
        s[0] = a[0, 0] * s[0] + b[0] * v
        return c[0] * s[0] + d * v
    if m == 2:
        s0 = a[0, 0] * s[0] + a[0, 1] * s[1] + b[0] * v
        s1 = a[1, 0] * s[0] + a[1, 1] * s[1] + b[1] * v
        s[0] = s0
        s[1] = s1
        return c[0] * s0 + c[1] * s1 + d * v
    new = b * v
    for i in range(m):
        for j in range(m):
            new[i] += a[i, j] * s[j]
    y = d * v
    for i in range(m):
        s[i] = new[i]
        y += c[i] * new[i]
    return y


@nb.njit(cache=False)
def chain_step(u, params, state):
    """u -> saturate -> input LTI -> inner static plant -> output LTI -> y.

    ``params = (low, high, inner_step, inner_params, n_inner, a1, b1, c1, d1, a2, b2, c2, d2)``;
    ``state = [inner state (n_inner), input LTI state, output LTI state]``.
    """
    low, high, inner, inner_params, n_inner, a1, b1, c1, d1, a2, b2, c2, d2 = params
    m1 = b1.size
    u = saturate(u, low, high)
    v = lti_step(u, a1, b1, c1, d1, state[n_inner:n_inner + m1])
    x = inner(v, inner_params, state[:n_inner])
    return lti_step(x, a2, b2, c2, d2, state[n_inner + m1:])
