"""Play and stop operator kernels (THEORY.md section 1).

Play:  z_i(k) = max(x(k) - r_i, min(x(k) + r_i, z_i(k-1)))
Stop:  e_i(k) = min(r_i, max(-r_i, x(k) - x(k-1) + e_i(k-1)))

Banks keep their state in caller-owned arrays that the kernels update in place. Each formula is
written once (``play_value`` / ``stop_value``); the bank and weighted-sum loops inline it.
"""

from __future__ import annotations

import numba as nb

# Reassociation lets LLVM vectorise the weighted sums; the compiled reduction order is fixed, so
# results stay deterministic and identical between chunked and one-shot runs.
FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def play_value(xk, r, z_prev):
    """One play operator, one sample: max(x - r, min(x + r, z_prev))."""
    return max(xk - r, min(xk + r, z_prev))


@nb.njit(cache=True, fastmath=FASTMATH, inline="always")
def stop_value(dx, r, e_prev):
    """One stop operator, one sample: min(r, max(-r, dx + e_prev)) with dx = x(k) - x(k-1)."""
    return min(r, max(-r, dx + e_prev))


@nb.njit(cache=True, fastmath=FASTMATH)
def play_bank_run(x, thresholds, z, out):
    """Run a play bank over ``x``; ``out[k, i]`` = F_{r_i}[x](k); ``z`` ends as the final state."""
    for k in range(x.size):
        xk = x[k]
        for i in range(thresholds.size):
            z[i] = play_value(xk, thresholds[i], z[i])
            out[k, i] = z[i]


@nb.njit(cache=True, fastmath=FASTMATH)
def stop_bank_run(x, x_prev, thresholds, e, out):
    """Run a stop bank over ``x``; ``out[k, i]`` = E_{r_i}[x](k). Returns the last input."""
    for k in range(x.size):
        dx = x[k] - x_prev
        for i in range(thresholds.size):
            e[i] = stop_value(dx, thresholds[i], e[i])
            out[k, i] = e[i]
        x_prev = x[k]
    return x_prev


@nb.njit(cache=True, fastmath=FASTMATH)
def play_sum_run(x, thresholds, weights, linear, offset, z, y):
    """y(k) = linear*x(k) + sum_i weights_i F_{r_i}[x](k) + offset (PI model, play form)."""
    for k in range(x.size):
        xk = x[k]
        acc = 0.0
        for i in range(thresholds.size):
            zi = play_value(xk, thresholds[i], z[i])
            z[i] = zi
            acc += weights[i] * zi
        y[k] = linear * xk + acc + offset


@nb.njit(cache=True, fastmath=FASTMATH)
def stop_sum_run(x, x_prev, thresholds, weights, linear, offset, e, y):
    """y(k) = linear*x(k) + sum_i weights_i E_{r_i}[x](k) + offset (stop form). Returns last x."""
    for k in range(x.size):
        xk = x[k]
        dx = xk - x_prev
        acc = 0.0
        for i in range(thresholds.size):
            ei = stop_value(dx, thresholds[i], e[i])
            e[i] = ei
            acc += weights[i] * ei
        y[k] = linear * xk + acc + offset
        x_prev = xk
    return x_prev


@nb.njit(cache=True)
def play_sum_step(x, r, p, p0, offset, z):
    """One sample of the play PI: p0*x + sum_i p_i F_{r_i}[x] + offset; ``z`` updated in place.

    No fastmath (the step kernels of models and plants call it and must agree bitwise with
    every other caller).
    """
    acc = 0.0
    for i in range(r.size):
        zi = play_value(x, r[i], z[i])
        z[i] = zi
        acc += p[i] * zi
    return p0 * x + acc + offset
