"""Controller kernels and the compiled closed loop (THEORY.md section 5).

PID parameter vector ``p`` (float64, length :data:`PID_NPARAMS`)::

    p[0] kp   p[1] ki   p[2] kd   p[3] Ts   p[4] u_min   p[5] u_max
    p[6] form (0 positional, 1 incremental)
    p[7] anti-windup (0 none, 1 conditional integration, 2 back-calculation)
    p[8] Ts / T_t (back-calculation gain; 0 otherwise)

PID state ``s`` (float64, length :data:`PID_NSTATE`)::

    s[0] integral term I = Ki Ts sum e (positional) / previous PID output (incremental)
    s[1] e(k-1)   s[2] e(k-2)

The command is ``u = sat(ff + u_PID)`` with ``ff`` the feedforward (0 for a plain PID): the
saturation and the anti-windup act on the total command, as in the hybrid structure
u = sat(PI^-1[yd] + u_PID) of Zhou et al. 2016, Fig. 5.

No fastmath here: the streaming step and every compiled loop must agree bitwise.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .operators import play_sum_run, stop_sum_run

PID_NPARAMS = 9
PID_NSTATE = 3
FF_PLAY = 0
FF_STOP = 1


@nb.njit(cache=True)
def _sat(v, lo, hi):
    return min(hi, max(lo, v))


@nb.njit(cache=True)
def pid_step(e, ff, p, s):
    """One PID sample; returns the saturated total command sat(ff + u_PID). ``s`` in place."""
    kp = p[0]
    ki_ts = p[1] * p[3]
    kd_ts = p[2] / p[3]
    lo = p[4]
    hi = p[5]
    aw = p[7]
    e1 = s[1]
    if p[6] == 0.0:
        # positional: u = Kp e + Ki Ts sum_{j<=k} e(j) + Kd/Ts (e - e(k-1))
        d = kd_ts * (e - e1)
        integ = s[0] + ki_ts * e
        v = ff + kp * e + integ + d
        u = _sat(v, lo, hi)
        if aw == 1.0:
            # conditional integration: freeze I when saturated and the increment pushes further
            if (v > hi and ki_ts * e > 0.0) or (v < lo and ki_ts * e < 0.0):
                integ = s[0]
                u = _sat(ff + kp * e + integ + d, lo, hi)
        elif aw == 2.0:
            # back-calculation: I <- I + Ts (Ki e + (u_sat - v) / T_t)
            integ = integ + p[8] * (u - v)
        s[0] = integ
    else:
        # incremental: du = Kp (e - e1) + Ki Ts e + Kd/Ts (e - 2 e1 + e2); u_PID = u_PID(k-1) + du
        du = kp * (e - e1) + ki_ts * e + kd_ts * (e - 2.0 * e1 + s[2])
        upid = s[0] + du
        v = ff + upid
        u = _sat(v, lo, hi)
        if aw != 0.0:
            # store the saturated command (its PID part), so nothing winds up
            upid = u - ff
        s[0] = upid
    s[2] = e1
    s[1] = e
    return u


@nb.njit(cache=True)
def feedforward_step(r, kind, thresholds, weights, fp, ops, x1, y1):
    """One sample of the inverse model through the model's own sum kernel.

    ``fp = [linear, offset, last_input]`` (``last_input`` used and updated by the stop form),
    ``ops`` the operator state, ``x1``/``y1`` one-element work arrays.
    """
    x1[0] = r
    if kind == FF_STOP:
        fp[2] = stop_sum_run(x1, fp[2], thresholds, weights, fp[0], fp[1], ops, y1)
    else:
        play_sum_run(x1, thresholds, weights, fp[0], fp[1], ops, y1)
    return y1[0]


@nb.njit(cache=True)
def hybrid_step(r, y, kind, thresholds, weights, fp, ops, x1, y1, p, s):
    """Streaming hybrid controller: sat(PI^-1[r](k) + u_PID(r - y))."""
    ff = feedforward_step(r, kind, thresholds, weights, fp, ops, x1, y1)
    return pid_step(r - y, ff, p, s)


@nb.njit(cache=True)
def _diverged(u, y, bound):
    return not (math.isfinite(u) and math.isfinite(y) and abs(y) <= bound)


# Kernels that take the plant's step *function* as an argument cannot be found in numba's cache
# (it would recompile and write a new cache file on every run), so they are compiled per process.
@nb.njit(cache=False)
def closed_loop_run(plant_step, plant_params, plant_state, r, ff, d_in, d_out, noise, y_init,
                    has_pid, p, s, bound, u_out, y_out):
    """The loop of :func:`hystcomp.simulate.simulate`; returns the number of samples completed.

    At sample k: u(k) = sat(ff(k) + PID(r(k) - y_meas)) (or ff(k) without PID), then
    y(k) = plant(u(k) + d_in(k)) + d_out(k) + noise(k), and y_meas <- y(k). Stops at the first
    non-finite u, y or |y| > bound and returns that sample's index (u_out, y_out hold it).
    """
    ym = y_init
    for k in range(r.size):
        if has_pid:
            u = pid_step(r[k] - ym, ff[k], p, s)
        else:
            u = ff[k]
        y = plant_step(u + d_in[k], plant_params, plant_state) + d_out[k] + noise[k]
        u_out[k] = u
        y_out[k] = y
        if _diverged(u, y, bound):
            return k
        ym = y
    return r.size


@nb.njit(cache=True)
def mean_squared_error_run(r, y, start):
    """(1/(N - start)) sum_{k >= start} (r(k) - y(k))^2, summed sequentially in k."""
    acc = 0.0
    for k in range(start, r.size):
        e = r[k] - y[k]
        acc += e * e
    return acc / (r.size - start)


@nb.njit(cache=False, parallel=True)
def batch_mse_run(plant_step, plant_params, states, r, ff, d_in, d_out, noise, y_init, params,
                  pid_states, bound, start, mse, n_done):
    """Per particle j: the closed loop with PID parameters ``params[j]``; MSE over k >= start.

    Each particle runs :func:`closed_loop_run` on its own state rows, so it equals a separate
    simulation bitwise. A diverging particle stops there, gets ``mse = inf`` and records the
    sample where it stopped in ``n_done``; particles share nothing writable.
    """
    n = r.size
    for j in nb.prange(params.shape[0]):
        u = np.empty(n)
        y = np.empty(n)
        done = closed_loop_run(plant_step, plant_params, states[j], r, ff, d_in, d_out, noise,
                               y_init, True, params[j], pid_states[j], bound, u, y)
        n_done[j] = done
        mse[j] = mean_squared_error_run(r, y, start) if done == n else np.inf


@nb.njit(cache=False, parallel=True)
def batch_signals_run(plant_step, plant_params, states, r, ff, d_in, d_out, noise, y_init,
                      params, pid_states, bound, u_out, y_out, n_done):
    """Like :func:`batch_mse_run` but records every particle's u and y (rows of u_out, y_out)."""
    for j in nb.prange(params.shape[0]):
        n_done[j] = closed_loop_run(plant_step, plant_params, states[j], r, ff, d_in, d_out,
                                    noise, y_init, True, params[j], pid_states[j], bound,
                                    u_out[j], y_out[j])


# numba cannot pass a tuple holding arrays or functions (the parameters of chained plants such
# as HammersteinPlant / MSMAActuator) into a prange body; those plants run the same loops
# compiled without ``parallel`` (prange is then range, results are bitwise the same).
batch_mse_run_serial = nb.njit(cache=False)(batch_mse_run.py_func)
batch_signals_run_serial = nb.njit(cache=False)(batch_signals_run.py_func)
