"""Step kernels of the model families in :mod:`hystcomp.models` (:ref:`theory §§9-11 <theory-9>`
and :ref:`§§15-16 <theory-15>`, :ref:`§18 <theory-18>`).

Every kernel has the model signature of :mod:`hystcomp.contract`, ``step(x, params, state) -> y``,
updates ``state`` (flat float64) in place and is driven over a whole signal by
:func:`hystcomp._kernels.plants.simulate_kernel`, so streaming and batch evaluation run the same
code and agree bitwise. No fastmath: the bisection inverse re-evaluates the forward kernels and
must see the numbers the forward run produces.
"""

from __future__ import annotations

import math

import numpy as np

from .cache import njit
from .operators import FASTMATH, check_state, play_sum_step, play_value
from .compose import composition
from .plants import saturate


# -- modified PI: play PI and dead-zone superposition (section 9) ----------------------------
@njit(cache=True, inline="always")
def dead_zone(v, d):
    """One-sided dead zone Z_d(v): max(v - d, 0) for d > 0, v for d = 0, min(v - d, 0) for d < 0."""
    if d > 0.0:
        return max(v - d, 0.0)
    if d < 0.0:
        return min(v - d, 0.0)
    return v


@njit(cache=True)
def dead_zone_sum(v, d, w):
    """S(v) = sum_i w_i Z_{d_i}(v) (memoryless)."""
    acc = 0.0
    for i in range(d.size):
        acc += w[i] * dead_zone(v, d[i])
    return acc


@njit(cache=True)
def modified_pi_step(x, params, state):
    """Modified PI: y = S(Gamma(x)) + c, or its inverse form x = Gamma'(S'(y - c)).

    ``params = (r, p, p0, g, d, w, c, dead_zone_first)``: Gamma is the play PI with thresholds r,
    weights p, linear weight p0 and offset g; S the dead-zone superposition (d, w); ``state`` the
    play outputs. ``dead_zone_first`` selects the inverse order.
    """
    r, p, p0, g, d, w, c, dead_zone_first = params
    check_state(state, r.size)
    if dead_zone_first:
        return play_sum_step(dead_zone_sum(x - c, d, w), r, p, p0, g, state)
    return dead_zone_sum(play_sum_step(x, r, p, p0, g, state), d, w) + c


# -- generalized PI (section 10) ---------------------------------------------------------------
@njit(cache=True, inline="always")
def tanh_envelope(v, env):
    """gamma(v) = a0 tanh(a1 v + a2) + a3 with ``env = (a0, a1, a2, a3)``."""
    return env[0] * math.tanh(env[1] * v + env[2]) + env[3]


@njit(cache=True)
def generalized_pi_step(x, params, state):
    """y = sum_i p_i S_{r_i}[x] + c, S_r[x](k) = max(gl(x) - r, min(gu(x) + r, S_r[x](k-1))).

    ``params = (r, p, c, loading, unloading)`` with the envelopes as 4-element arrays
    (:func:`tanh_envelope`); ``state`` the generalized play outputs.
    """
    r, p, c, loading, unloading = params
    check_state(state, r.size)
    gl = tanh_envelope(x, loading)
    gu = tanh_envelope(x, unloading)
    acc = 0.0
    for i in range(r.size):
        s = max(gl - r[i], min(gu + r[i], state[i]))
        state[i] = s
        acc += p[i] * s
    return acc + c


@njit(cache=True)
def generalized_pi_inverse_step(y, params, state):
    """x = gamma^-1(PI^-1[y]) for equal envelopes; the PI^-1 output is clipped into the band.

    ``params = (r, p, p0, offset, env, band_low, band_high)``; gamma^-1(w) =
    (atanh((w - a3)/a0) - a2)/a1.
    """
    r, p, p0, offset, env, band_low, band_high = params
    check_state(state, r.size)
    w = saturate(play_sum_step(y, r, p, p0, offset, state), band_low, band_high)
    return (math.atanh((w - env[3]) / env[0]) - env[2]) / env[1]


# -- KP (ramp hysterons as clipped plays, section 11) ---------------------------------------
@njit(cache=True)
def kp_model_step(u, params, state):
    """KP model: xi_i = clip((F_{h_i}[u] - m_i)/a + 1/2, 0, 1), y = l*u + sum_i w_i xi_i + c.

    Hysteron i is a play of half-width h_i about centre m_i followed by a unit ramp of width a
    (rising over [alpha_i, alpha_i + a], falling over [beta_i - a, beta_i] with
    m = (alpha + beta)/2, h = (alpha - beta + a)/2). ``state`` holds the play outputs;
    ``params = (centre, half_width, w, inv_a, linear, offset, low, high)``.
    """
    m, h, w, inv_a, linear, offset, low, high = params
    check_state(state, w.size)
    u = saturate(u, low, high)
    acc = 0.0
    for i in range(w.size):
        z = play_value(u, h[i], state[i])
        state[i] = z
        acc += w[i] * min(1.0, max(0.0, (z - m[i]) * inv_a + 0.5))
    return linear * u + acc + offset


# -- PI with creep (section 15) -----------------------------------------------------------------
@njit(cache=True)
def pi_creep_step(x, params, state):
    """PI with creep: y = w + sum_j c_j (x_j - w) + c, w = PI[u], or its exact inverse.

    ``params = (r, p, p0, a, cw, offset, inverse)``; ``state = [z_1 .. z_n, x_1 .. x_m]``
    (the play outputs, then the creep lags x_j(k) = a_j x_j(k-1) + (1 - a_j) w(k)). Forward
    (``inverse`` False): the play PI (r, p, p0, no offset) maps the input u to w. Inverse:
    the input is the desired output y, w = (y - c - sum_j c_j a_j x_j(k-1)) / s with
    s = 1 - sum_j c_j a_j, and the play PI (r, p, p0) given here is the PI inverse, mapping w to
    the command u. Both update the lags with w.
    """
    r, p, p0, a, cw, offset, inverse = params
    n = r.size
    m = a.size
    check_state(state, n + m)
    lags = state[n:n + m]
    if inverse:
        past = 0.0
        slope = 1.0
        for j in range(m):
            past += cw[j] * a[j] * lags[j]
            slope -= cw[j] * a[j]
        w = (x - offset - past) / slope
        out = play_sum_step(w, r, p, p0, 0.0, state[:n])
    else:
        w = play_sum_step(x, r, p, p0, 0.0, state[:n])
    creep = 0.0
    for j in range(m):
        lag = a[j] * lags[j] + (1.0 - a[j]) * w
        lags[j] = lag
        creep += cw[j] * (lag - w)
    if inverse:
        return out
    return w + creep + offset


# -- rate-dependent PI (section 16) ---------------------------------------------------------------
@njit(cache=True, inline="always")
def rate_widening(u, kappa, base, u_prev):
    """d(k) = base + kappa |u(k) - u(k-1)| with base = a d(k-1): the threshold widening
    beta v(k), v(k) = a v(k-1) + (1 - a) |u(k) - u(k-1)| / T_s the low-passed rate and
    kappa = beta (1 - a) / T_s. With a = 0 (no filter) base is 0 and d = kappa |du| exactly."""
    return base + kappa * abs(u - u_prev)


@njit(cache=True, fastmath=FASTMATH)
def rate_play_sum(u, r, p, p0, d, offset, z, widened):
    """p0 u + sum_i p_i F_i(k) + offset, F_i(k) = max(u - r_i(k), min(u + r_i(k), z_i)) with
    the thresholds r_i(k) = r_i + d (d the widening of :func:`rate_widening`, written into
    ``widened``); ``z`` in place.

    The sum is :func:`~hystcomp._kernels.operators.play_sum_step` compiled as in the classical
    PI's kernel, so d = 0 gives the classical PI bitwise; one compiled function serves the
    model and every trial of its inverse, which see the same numbers."""
    for i in range(r.size):
        widened[i] = r[i] + d
    return play_sum_step(u, widened, p, p0, offset, z)


@njit(cache=True)
def rate_pi_step(x, params, state):
    """Rate-dependent PI, y = p0 u + sum_i p_i F_{r_i(k)}[u] + c, or its inverse.

    ``params = (r, p, p0, kappa, a, offset, inverse)``; ``state = [z_1 .. z_n, u(k-1), d(k-1)]``
    with r_i(k) = r_i + d(k), d(k) = a d(k-1) + kappa |u(k) - u(k-1)| (:func:`rate_widening`;
    a = 0: the sampled rate unfiltered). Forward (``inverse`` False): :func:`rate_play_sum` of
    ``x``. Inverse:
    ``x`` is the desired output y and the command a root of f(u) = y, f the one-step map from
    the state (continuous; its slope is p0 > 0 once u is far enough from u(k-1)), searched on
    the side of u(k-1) where y lies: steps of |y - f(u(k-1))| / p0, doubled until f passes y,
    bracket the root, which bisection shrinks to adjacent floats (the end nearer y is taken).
    Both forms advance the plays, u(k-1) and d(k-1) with the command, so the state is the
    forward model's.
    """
    r, p, p0, kappa, a, offset, inverse = params
    n = r.size
    check_state(state, n + 2)
    z = state[:n]
    u_prev = state[n]
    base = a * state[n + 1]
    u = x
    widened = np.empty(n)
    if inverse:
        scratch = np.empty(n)
        scratch[:] = z
        f_lo = rate_play_sum(u_prev, r, p, p0, base, offset, scratch, widened)
        u = u_prev
        if f_lo != x:
            side = 1.0 if f_lo < x else -1.0
            step = abs(x - f_lo) / p0
            lo = u_prev
            hi = u_prev + side * step
            f_hi = f_lo
            while math.isfinite(hi):
                scratch[:] = z
                f_hi = rate_play_sum(hi, r, p, p0, rate_widening(hi, kappa, base, u_prev),
                                     offset, scratch, widened)
                if side * (f_hi - x) >= 0.0:
                    break
                lo, f_lo = hi, f_hi
                step *= 2.0
                hi = u_prev + side * step
            while True:
                mid = 0.5 * (lo + hi)
                if not (min(lo, hi) < mid < max(lo, hi)):
                    break
                scratch[:] = z
                f_mid = rate_play_sum(mid, r, p, p0, rate_widening(mid, kappa, base, u_prev),
                                      offset, scratch, widened)
                if side * (f_mid - x) < 0.0:
                    lo, f_lo = mid, f_mid
                else:
                    hi, f_hi = mid, f_mid
            u = hi if abs(f_hi - x) <= abs(f_lo - x) else lo
    d = rate_widening(u, kappa, base, u_prev)
    y = rate_play_sum(u, r, p, p0, d, offset, z, widened)
    state[n + 1] = d
    state[n] = u
    return u if inverse else y


# -- PI with a polynomial output map (section 18) ---------------------------------------------
@njit(cache=True, inline="always")
def polynomial(v, a):
    """g(v) = sum_k a[k-1] v^k, k = 1..d (no constant term), by Horner's rule."""
    acc = 0.0
    for k in range(a.size - 1, -1, -1):
        acc = acc * v + a[k]
    return acc * v


@njit(cache=True)
def pi_poly_step(x, params, state):
    """PI with a polynomial output map: y = g(v) + c, v = PI[u], or its branch inverse.

    ``params = (r, p, p0, a, offset, low, high, anchor, sign, inverse)``; ``state`` the play
    outputs. Forward (``inverse`` False): the play PI (r, p, p0, no offset) maps u to v, and
    :func:`polynomial` of ``a`` gives y. Inverse: g is strictly monotone on the branch
    [low, high] (ends may be infinite; ``anchor`` a finite point of it, ``sign`` +1 where g
    rises, -1 where it falls): the desired output y is clipped to g's values on the branch,
    the root of g(v) = y - c there is bracketed (an infinite end replaced by steps from the
    anchor, doubled until g passes y) and bisected to adjacent floats (the end nearer y is
    taken), and the play PI given here, the PI inverse, maps v to the command u.
    """
    r, p, p0, a, offset, low, high, anchor, sign, inverse = params
    check_state(state, r.size)
    if not inverse:
        return polynomial(play_sum_step(x, r, p, p0, 0.0, state), a) + offset
    t = sign * (x - offset)
    lo = low
    hi = high
    step = 1.0 + abs(anchor)
    if not math.isfinite(lo):
        lo = anchor - step
        while math.isfinite(lo) and sign * polynomial(lo, a) > t:
            step *= 2.0
            lo = anchor - step
    step = 1.0 + abs(anchor)
    if not math.isfinite(hi):
        hi = anchor + step
        while math.isfinite(hi) and sign * polynomial(hi, a) < t:
            step *= 2.0
            hi = anchor + step
    h_lo = sign * polynomial(lo, a)
    h_hi = sign * polynomial(hi, a)
    if t <= h_lo:
        v = lo
    elif t >= h_hi:
        v = hi
    else:
        while True:
            mid = 0.5 * (lo + hi)
            if not lo < mid < hi:
                break
            h_mid = sign * polynomial(mid, a)
            if h_mid < t:
                lo, h_lo = mid, h_mid
            else:
                hi, h_hi = mid, h_mid
        v = hi if h_hi - t <= t - h_lo else lo
    return play_sum_step(v, r, p, p0, 0.0, state)


# -- monotone bisection inverse (section 11) ---------------------------------------------------
@composition()
def _trial(forward):
    """``trial(fparams, state, scratch, u)``: the output of ``forward`` at ``u`` from ``state``
    without committing it (works on ``scratch``)."""

    def trial(fparams, state, scratch, u):
        scratch[:] = state
        return forward(u, fparams, scratch)

    return trial


@composition()
def bisection_inverse(forward):
    """Model kernel of the inverse of ``forward`` by bisection on its nondecreasing one-step map.

    ``step(y, params, state) -> u`` with ``params = (forward_params, n, low, high, tol)`` and
    ``state = [forward state (n), u(k-1)]``. An unreachable y is first clipped to
    [forward(low), forward(high)] from the frozen state. With f(u) = forward(u) - y: if
    f(u(k-1)) < 0 the smallest u in (u(k-1), high] with f(u) >= 0, if f(u(k-1)) > 0 the
    largest u in [low, u(k-1)) with f(u) <= 0, else u(k-1): the least motion on flat parts
    (also for a clipped target: the input stops where the output reaches its limit instead of
    running on to the end of the range). The bracket shrinks to ``tol`` (or to adjacent
    floats); the forward state is then advanced once with the solution.
    """
    trial = _trial(forward)

    def bisection_inverse_step(y, params, state):
        fparams, n, low, high, tol = params
        check_state(state, n + 1)
        s = state[:n]
        scratch = np.empty(n)
        u_prev = state[n]
        y = min(max(y, trial(fparams, s, scratch, low)),
                trial(fparams, s, scratch, high))
        f0 = trial(fparams, s, scratch, u_prev) - y
        if f0 < 0.0:
            lo, hi = u_prev, high
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if not lo < mid < hi:
                    break
                if trial(fparams, s, scratch, mid) - y >= 0.0:
                    hi = mid
                else:
                    lo = mid
            u = hi
        elif f0 > 0.0:
            lo, hi = low, u_prev
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if not lo < mid < hi:
                    break
                if trial(fparams, s, scratch, mid) - y <= 0.0:
                    lo = mid
                else:
                    hi = mid
            u = lo
        else:
            u = u_prev
        forward(u, fparams, s)
        state[n] = u
        return u

    return bisection_inverse_step


# -- regressors of the Preisach fit -------------------------------------------------------------
@njit(cache=True)
def relay_states_run(u, alpha, beta, low, high, state, out):
    """out[k, i] = relay i after u[k] (up, 1, if u >= alpha_i; down, 0, if u <= beta_i).

    The same switching rule as :func:`hystcomp._kernels.plants.preisach_step`, which evaluates
    the Preisach model; ``state`` is updated in place.
    """
    for k in range(u.size):
        uk = saturate(u[k], low, high)
        for i in range(alpha.size):
            if uk >= alpha[i]:
                state[i] = 1.0
            elif uk <= beta[i]:
                state[i] = 0.0
            out[k, i] = state[i]


@njit(cache=True)
def generalized_play_bank_run(gl, gu, r, state, out):
    """out[k, i] = S_{r_i}(k) = max(gl[k] - r_i, min(gu[k] + r_i, S_{r_i}(k-1))), the
    generalized plays of :func:`generalized_pi_step` on precomputed envelope values."""
    for k in range(gl.size):
        for i in range(r.size):
            s = max(gl[k] - r[i], min(gu[k] + r[i], state[i]))
            state[i] = s
            out[k, i] = s


@njit(cache=True)
def rate_play_bank_run(u, r, kappa, a, z, u_prev, d_prev, out):
    """out[k, i] = F_i(k) of :func:`rate_play_sum` (the same thresholds r_i + d(k),
    d(k) = a d(k-1) + kappa |u(k) - u(k-1)|, and play formula) over ``u``; ``z`` ends as the
    final play state. Returns the last input and widening."""
    for k in range(u.size):
        uk = u[k]
        d = rate_widening(uk, kappa, a * d_prev, u_prev)
        for i in range(r.size):
            z[i] = play_value(uk, r[i] + d, z[i])
            out[k, i] = z[i]
        u_prev, d_prev = uk, d
    return u_prev, d_prev


# -- Hammerstein: PI then LTI (section 17) --------------------------------------------------------
@njit(cache=True, inline="always")
def _lti_past(a, b, gs, ws):
    """The past terms of G(q): -sum_i a_i g(k-i) + sum_{j>=1} b_j w(k-j), with ``gs`` =
    g(k-1) .. g(k-na) and ``ws`` = w(k-1) .. w(k-nb+1)."""
    acc = 0.0
    for i in range(a.size):
        acc -= a[i] * gs[i]
    for j in range(1, b.size):
        acc += b[j] * ws[j - 1]
    return acc


@njit(cache=True, inline="always")
def _lti_shift(gs, ws, g, w):
    """Shift g(k) into ``gs`` and w(k) into ``ws`` (the past of :func:`_lti_past`)."""
    for i in range(gs.size - 1, 0, -1):
        gs[i] = gs[i - 1]
    if gs.size:
        gs[0] = g
    for j in range(ws.size - 1, 0, -1):
        ws[j] = ws[j - 1]
    if ws.size:
        ws[0] = w


@njit(cache=True)
def hammerstein_step(x, params, state):
    """Hammerstein model y = G(q)[H[u]] + c, H a play PI, G = B(q^-1)/A(q^-1), or its inverse.

    ``params = (r, p, p0, a, b, offset, inverse)`` with ``a = [a_1..a_na]``,
    ``b = [b_0..b_{nb-1}]``; ``state = [z_1 .. z_n, g(k-1) .. g(k-na), v(k-1) .. v(k-nb+1)]``
    with g = y - c the output of G. Forward (``inverse`` False): v(k) = H[u](k) (the play PI
    r, p, p0, no offset), g(k) = -sum_i a_i g(k-i) + sum_j b_j v(k-j) and y(k) = g(k) + c.
    Inverse: ``x`` is the desired output, g(k) = x - c,
    v(k) = (g(k) + sum_i a_i g(k-i) - sum_{j>=1} b_j v(k-j)) / b_0 (the past g being those of
    the past desired outputs) and the play PI given here is H's inverse, mapping v(k) to the
    command. Both shift g(k) and v(k) into the state.
    """
    r, p, p0, a, b, offset, inverse = params
    n = r.size
    na = a.size
    nb = b.size
    check_state(state, n + na + nb - 1)
    gs = state[n:n + na]
    vs = state[n + na:n + na + nb - 1]
    acc = _lti_past(a, b, gs, vs)
    if inverse:
        g = x - offset
        v = (g - acc) / b[0]
        out = play_sum_step(v, r, p, p0, 0.0, state[:n])
    else:
        v = play_sum_step(x, r, p, p0, 0.0, state[:n])
        g = acc + b[0] * v
        out = g + offset
    _lti_shift(gs, vs, g, v)
    return out


@composition()
def static_hammerstein(static_step):
    """Hammerstein model y = c + G(q)[S[L[u]] - c] over a static model kernel S, L a first-order
    input lag, or its inverse over the kernel of S's inverse (theory section 17).

    ``params = (static_params, n_static, a, b, offset, inverse, lag)`` with ``a = [a_1..a_na]``,
    ``b = [b_0..b_{nb-1}]`` and ``lag`` = e^(-T_s/tau) of L (0: no lag, L = 1);
    ``state = [static state (n_static), g(k-1) .. g(k-na), w(k-1) .. w(k-nb+1)]``, then
    x(k-1), the lagged input, when ``lag`` > 0. Forward (``inverse`` False):
    x(k) = lag x(k-1) + (1 - lag) u(k), w(k) = S[x](k) - c,
    g(k) = -sum_i a_i g(k-i) + sum_j b_j w(k-j) and y(k) = g(k) + c. Inverse: ``x`` is the
    desired output, g(k) = x - c, w(k) = (g(k) + sum_i a_i g(k-i) - sum_{j>=1} b_j w(k-j)) / b_0,
    ``static_step`` (S's inverse) maps w(k) + c to the lagged command x(k) and the lead
    u(k) = (x(k) - lag x(k-1)) / (1 - lag) to the command. Both shift g(k) and w(k) (and x(k))
    into the state.
    """

    def static_hammerstein_step(x, params, state):
        sparams, ns, a, b, offset, inverse, lag = params
        na = a.size
        nb = b.size
        nl = 1 if lag > 0.0 else 0
        check_state(state, ns + na + nb - 1 + nl)
        gs = state[ns:ns + na]
        ws = state[ns + na:ns + na + nb - 1]
        last = ns + na + nb - 1
        acc = _lti_past(a, b, gs, ws)
        if inverse:
            g = x - offset
            w = (g - acc) / b[0]
            out = static_step(w + offset, sparams, state[:ns])
            if nl:
                lagged = out
                out = (lagged - lag * state[last]) / (1.0 - lag)
                state[last] = lagged
        else:
            if nl:
                x = lag * state[last] + (1.0 - lag) * x
                state[last] = x
            w = static_step(x, sparams, state[:ns]) - offset
            g = acc + b[0] * w
            out = g + offset
        _lti_shift(gs, ws, g, w)
        return out

    return static_hammerstein_step


# -- hysteretic oscillator: g(PI) restoring force inside a mass-spring-damper (section 17) --------
@njit(cache=True, inline="always")
def _oscillator_acceleration(uk, y, v, m, c, k, r, p, a, z):
    """(u - c v - g(k y + sum_i p_i F_i)) / m with the plays F_i = max(y - r_i, min(y + r_i, z_i))
    taken from the committed play states ``z`` (not updated) and g the :func:`polynomial` of
    ``a`` (``a = [1]``: the identity)."""
    force = k * y
    for i in range(r.size):
        force += p[i] * play_value(y, r[i], z[i])
    return (uk - c * v - polynomial(force, a)) / m


@njit(cache=True)
def hysteretic_oscillator_step(x, params, state):
    """Hysteretic oscillator m y'' + c y' + g(k y + sum_i p_i F_{r_i}[y]) = u over one sample.

    ``params = (m, c, k, r, p, a, substeps, sample_time)``, g the :func:`polynomial` of ``a``;
    ``state = [y, y', u(k-1), z_1 .. z_n]``. The input is linear between u(k-1) and u(k) = ``x``;
    ``substeps`` classical RK4 steps of ``sample_time / substeps`` integrate (y, y') from the
    end of the previous sample, the plays evaluated from their committed states at every stage
    and committed at the end of each step. Returns y(k).
    """
    m, c, k, r, p, a, substeps, ts = params
    n = r.size
    check_state(state, 3 + n)
    z = state[3:3 + n]
    y = state[0]
    v = state[1]
    u0 = state[2]
    du = (x - u0) / substeps
    h = ts / substeps
    for s in range(substeps):
        ua = u0 + s * du
        um = ua + 0.5 * du
        ub = u0 + (s + 1) * du
        a1 = _oscillator_acceleration(ua, y, v, m, c, k, r, p, a, z)
        y2 = y + 0.5 * h * v
        v2 = v + 0.5 * h * a1
        a2 = _oscillator_acceleration(um, y2, v2, m, c, k, r, p, a, z)
        y3 = y + 0.5 * h * v2
        v3 = v + 0.5 * h * a2
        a3 = _oscillator_acceleration(um, y3, v3, m, c, k, r, p, a, z)
        y4 = y + h * v3
        v4 = v + h * a3
        a4 = _oscillator_acceleration(ub, y4, v4, m, c, k, r, p, a, z)
        y += h * (v + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
        v += h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0
        for i in range(n):
            z[i] = play_value(y, r[i], z[i])
    state[0] = y
    state[1] = v
    state[2] = x
    return y


# -- Duhem oscillator: m y'' + c y' + k y + z = u, dz/dt = f_s(z) dy/dt (section 17) ------------
@njit(cache=True, inline="always")
def duhem_slope(z, z_low, z_high, a):
    """f(z) = sum_j a_j phi_j(z), phi_j the hat functions on the n = a.size knots spaced
    uniformly from z_low to z_high: linear interpolation of a, z clipped to the knots (f is
    a(0) below z_low and a(n-1) above z_high)."""
    x = (min(z_high, max(z_low, z)) - z_low) / (z_high - z_low) * (a.size - 1)
    i = min(int(x), a.size - 2)
    return a[i] + (x - i) * (a[i + 1] - a[i])


@njit(cache=True, inline="always")
def _duhem_rate(z, v, z_low, z_high, rising, falling):
    """dz/dt = f_s(z) v with f_+ of ``rising`` for v > 0, f_- of ``falling`` otherwise (at
    v = 0 both give 0)."""
    if v > 0.0:
        return duhem_slope(z, z_low, z_high, rising) * v
    return duhem_slope(z, z_low, z_high, falling) * v


@njit(cache=True)
def duhem_oscillator_step(x, params, state):
    """Duhem oscillator m y'' + c y' + k y + z = u, dz/dt = f_s(z) y', over one sample.

    ``params = (m, c, k, z_low, z_high, rising, falling, substeps, sample_time)``, f_+ and f_- the
    :func:`duhem_slope` of ``rising`` and ``falling``; ``state = [y, y', u(k-1), z]``. The
    input is linear between u(k-1) and u(k) = ``x``; ``substeps`` classical RK4 steps of
    ``sample_time / substeps`` integrate (y, y', z), s = sign(y') at every stage. Returns y(k).
    """
    m, c, k, zl, zh, rising, falling, substeps, ts = params
    check_state(state, 4)
    y = state[0]
    v = state[1]
    u0 = state[2]
    z = state[3]
    du = (x - u0) / substeps
    h = ts / substeps
    for s in range(substeps):
        ua = u0 + s * du
        um = ua + 0.5 * du
        ub = u0 + (s + 1) * du
        a1 = (ua - c * v - k * y - z) / m
        w1 = _duhem_rate(z, v, zl, zh, rising, falling)
        y2 = y + 0.5 * h * v
        v2 = v + 0.5 * h * a1
        z2 = z + 0.5 * h * w1
        a2 = (um - c * v2 - k * y2 - z2) / m
        w2 = _duhem_rate(z2, v2, zl, zh, rising, falling)
        y3 = y + 0.5 * h * v2
        v3 = v + 0.5 * h * a2
        z3 = z + 0.5 * h * w2
        a3 = (um - c * v3 - k * y3 - z3) / m
        w3 = _duhem_rate(z3, v3, zl, zh, rising, falling)
        y4 = y + h * v3
        v4 = v + h * a3
        z4 = z + h * w3
        a4 = (ub - c * v4 - k * y4 - z4) / m
        w4 = _duhem_rate(z4, v4, zl, zh, rising, falling)
        y += h * (v + 2.0 * v2 + 2.0 * v3 + v4) / 6.0
        v += h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0
        z += h * (w1 + 2.0 * w2 + 2.0 * w3 + w4) / 6.0
    state[0] = y
    state[1] = v
    state[2] = x
    state[3] = z
    return y


@njit(cache=True)
def duhem_operator_step(x, params, state):
    """The Duhem operator z[y] of a displacement: dz/dy = f_s(z), s = sign(y(k) - y(k-1)).

    ``params = (z_low, z_high, rising, falling, substeps)``; ``state = [y(k-1), z]``. ``substeps``
    classical RK4 steps in y integrate z from y(k-1) to y(k) = ``x`` (rate independent: only
    the path of y counts). Returns z(k).
    """
    zl, zh, rising, falling, substeps = params
    check_state(state, 2)
    h = (x - state[0]) / substeps
    a = rising if h > 0.0 else falling
    z = state[1]
    for _ in range(substeps):
        g1 = duhem_slope(z, zl, zh, a)
        g2 = duhem_slope(z + 0.5 * h * g1, zl, zh, a)
        g3 = duhem_slope(z + 0.5 * h * g2, zl, zh, a)
        g4 = duhem_slope(z + h * g3, zl, zh, a)
        z += h * (g1 + 2.0 * g2 + 2.0 * g3 + g4) / 6.0
    state[0] = x
    state[1] = z
    return z
