"""Closed-loop simulation of a controller and a plant, single and batched over PID gains.

Loop timing (the real-time convention)
--------------------------------------
At sample k the controller reads the latest measurement ``y_meas`` (the output produced by
``u(k-1)``; before the first sample ``y_meas = initial_measurement``, by default ``r(0)``, i.e.
the loop starts without error), computes ``u(k) = controller.step(r(k), y_meas)``; the plant
receives ``u(k) + d_in(k)`` and produces ``y(k)``; the output disturbance ``d_out(k)`` and the
plant's measurement noise are added, and ``y(k)`` becomes the next ``y_meas``. The recorded
``y`` is this measured output and ``e(k) = r(k) - y(k)`` is what the metrics see. With a static
plant and its exact inverse as feedforward, the open-loop error is therefore at round-off.

Engines
-------
Built-in compiled plants (:class:`~hystcomp.plants.CompiledPlant`) with built-in controllers
(:class:`~hystcomp.control.InverseFeedforward`, :class:`~hystcomp.control.PID`,
:class:`~hystcomp.control.HybridController`) run in one compiled loop; the feedforward is open
loop in ``r`` and is precomputed by the model's own kernel. Any other plant (``reset()``,
``step(u) -> y``) or controller (``reset()``, ``step(r_k, y_k) -> u_k``) runs in a Python loop.
Both engines give bitwise the same result for built-in objects.

Divergence
----------
A run stops at the first sample where ``u`` or ``y`` is not finite or ``|y|`` exceeds
``divergence_bound`` (default ``1e6 * max(1, max|r|)``). The remaining samples are NaN, the
result is flagged ``diverged`` and its metrics are ``inf``.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._kernels import control as _kc
from ._validation import as_float, as_int, as_matrix, as_signal
from .control import PID, HybridController, InverseFeedforward
from .display import RichDisplay
from .errors import ShapeError, ValidationError
from .metrics import tracking_metrics
from .plants.base import CompiledPlant

__all__ = ["SimulationResult", "BatchSimulationResult", "simulate", "simulate_gains"]

_ENGINES = ("auto", "compiled", "python")
_METRIC_NAMES = ("error_rate_percent", "mse", "rmse", "mae", "max_abs_error", "nrmse_percent")


@dataclass(frozen=True)
class SimulationResult(RichDisplay):
    """One closed-loop (or open-loop) run (shown in Jupyter as a metrics table and :meth:`plot`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time in seconds, ``k * sample_time``.
    reference, u, y, e : ndarray, shape (N,)
        Desired output ``r``, controller command ``u``, measured output ``y`` and tracking
        error ``e = r - y``. NaN after a divergence.
    metrics : dict
        :func:`hystcomp.metrics.tracking_metrics` over ``k >= start`` (``inf`` if diverged).
    sample_time : float
    start : int
        First sample of the evaluation window.
    input_disturbance, output_disturbance : ndarray, shape (N,)
    diverged : bool
    n_completed : int
        Samples simulated before a divergence (``N`` otherwise).
    engine : str
        ``"compiled"`` or ``"python"``.
    input_unit, output_unit : str
    """

    t: np.ndarray
    reference: np.ndarray
    u: np.ndarray
    y: np.ndarray
    e: np.ndarray
    metrics: dict
    sample_time: float
    start: int
    input_disturbance: np.ndarray
    output_disturbance: np.ndarray
    diverged: bool
    n_completed: int
    engine: str
    input_unit: str = ""
    output_unit: str = ""

    def plot(self) -> Any:
        """One figure: tracking, input-output loop and error (:func:`plot_simulation`)."""
        from .control.plotting import plot_simulation

        return plot_simulation(self)

    def to_csv_text(self) -> str:
        """The signals as CSV text with a header: t, reference, u, y, e, d_in, d_out."""
        cols = np.column_stack([self.t, self.reference, self.u, self.y, self.e,
                                self.input_disturbance, self.output_disturbance])
        lines = ["t,reference,u,y,e,input_disturbance,output_disturbance"]
        lines += [",".join(repr(float(v)) for v in row) for row in cols]
        return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class BatchSimulationResult:
    """Many PID gain sets on the same plant, reference and disturbance.

    Attributes
    ----------
    gains : ndarray, shape (m, 3)
        ``[kp, ki, kd]`` per particle.
    mse : ndarray, shape (m,)
        Mean squared tracking error over ``k >= start`` (output unit squared), summed
        sequentially in k; ``inf`` for a diverged particle. This is the tuning fitness.
    diverged : ndarray of bool, shape (m,)
    n_completed : ndarray of int, shape (m,)
        Samples simulated before the divergence (``N`` otherwise).
    u, y : ndarray, shape (m, N) or None
        The signals, when requested (``return_signals=True``); after a divergence, the
        samples past ``n_completed`` are NaN.
    """

    gains: np.ndarray
    mse: np.ndarray
    diverged: np.ndarray
    n_completed: np.ndarray
    u: np.ndarray | None = field(default=None)
    y: np.ndarray | None = field(default=None)


# -- inputs ---------------------------------------------------------------------------------
def _controller_sample_time(controller) -> float | None:
    if isinstance(controller, PID):
        return controller.sample_time
    if isinstance(controller, HybridController):
        return controller.pid.sample_time
    return None


def _reference(reference, sample_time, controller, owner: str) -> tuple[np.ndarray, float]:
    """``(r, Ts)`` from an array (+ sample_time or the controller's) or an object with t/values."""
    if hasattr(reference, "values") and hasattr(reference, "t"):
        r = as_signal(reference.values, "reference.values", owner)
        t = as_signal(reference.t, "reference.t", owner)
        if t.size != r.size:
            raise ShapeError(f"reference.t and reference.values of {owner} must have the same "
                             f"length; got {t.size} and {r.size}")
        if sample_time is None:
            if r.size < 2:
                raise ValidationError(f"reference of {owner} needs at least 2 samples to infer "
                                      "sample_time from reference.t; pass sample_time")
            sample_time = float(t[1] - t[0])
        return r, as_float(sample_time, "sample_time", owner, low=0.0, low_open=True)
    r = as_signal(reference, "reference", owner)
    if sample_time is None:
        sample_time = _controller_sample_time(controller)
        if sample_time is None:
            raise ValidationError(f"sample_time of {owner} is required when reference is an "
                                  "array and the controller has no PID sample_time; got None")
    return r, as_float(sample_time, "sample_time", owner, low=0.0, low_open=True)


def _disturbance(disturbance, n: int, owner: str) -> tuple[np.ndarray, np.ndarray]:
    """``(d_in, d_out)``: an array is an output disturbance; an object has .values/.entry."""
    zeros = np.zeros(n)
    if disturbance is None:
        return zeros, zeros.copy()
    if hasattr(disturbance, "values") and hasattr(disturbance, "entry"):
        entry = disturbance.entry
        if entry not in ("output", "input"):
            raise ValidationError(f"disturbance.entry of {owner} must be 'output' or 'input'; "
                                  f"got {entry!r}")
        d = as_signal(disturbance.values, "disturbance.values", owner)
    else:
        entry = "output"
        d = as_signal(disturbance, "disturbance", owner)
    if d.size != n:
        raise ShapeError(f"disturbance of {owner} must have the length of the reference "
                         f"({n}); got length {d.size}")
    return (d, zeros) if entry == "input" else (zeros, d)


def _common(plant, reference, sample_time, controller, disturbance, initial_measurement,
            divergence_bound, start, owner):
    if not (callable(getattr(plant, "reset", None)) and callable(getattr(plant, "step", None))):
        raise TypeError(f"plant of {owner} must have reset() and step(u); got "
                        f"{type(plant).__name__}")
    r, ts = _reference(reference, sample_time, controller, owner)
    d_in, d_out = _disturbance(disturbance, r.size, owner)
    y0 = float(r[0]) if initial_measurement is None else as_float(
        initial_measurement, "initial_measurement", owner)
    if divergence_bound is None:
        bound = 1e6 * max(1.0, float(np.max(np.abs(r))))
    else:
        bound = as_float(divergence_bound, "divergence_bound", owner, low=0.0, low_open=True)
    k0 = as_int(start, "start", owner, low=0, high=r.size - 1)
    return r, ts, d_in, d_out, y0, bound, k0


def _loop_spec(controller, r: np.ndarray):
    """``(ff, has_pid, params, pid_state)`` of a built-in controller for the compiled loop."""
    if isinstance(controller, InverseFeedforward):
        return controller.signal(r), False, np.zeros(_kc.PID_NPARAMS), np.zeros(_kc.PID_NSTATE)
    if isinstance(controller, PID):
        return np.zeros(r.size), True, controller._params.copy(), np.zeros(_kc.PID_NSTATE)
    return (controller.feedforward.signal(r), True, controller._params.copy(),
            np.zeros(_kc.PID_NSTATE))


def _is_builtin(controller) -> bool:
    return isinstance(controller, (InverseFeedforward, PID, HybridController))


# -- single run -----------------------------------------------------------------------------
def simulate(plant, controller, reference, disturbance=None, *, sample_time: float | None = None,
             initial_measurement: float | None = None, start: int = 0,
             divergence_bound: float | None = None, engine: str = "auto") -> SimulationResult:
    """Run ``controller`` against ``plant`` over ``reference`` (see the module docstring).

    Parameters
    ----------
    plant : Plant
        Anything with ``reset()`` and ``step(u) -> y``; a :class:`CompiledPlant` runs compiled.
    controller : InverseFeedforward, PID, HybridController, or any object with ``reset()`` and
        ``step(reference_k, measurement_k) -> u_k``.
    reference : array_like or object with ``.t`` and ``.values``
        Desired output ``r(k)``. For an array, ``sample_time`` (or the controller's PID sample
        time) gives ``t = k * Ts``; for an object, ``Ts = t[1] - t[0]`` unless given.
    disturbance : array_like or object with ``.values`` and ``.entry``, optional
        An array is added to the plant output; an object with ``entry == "input"`` is added to
        the plant input instead. Same length as the reference.
    sample_time : float, optional
    initial_measurement : float, optional
        ``y_meas`` before the first sample; default ``r(0)``.
    start : int, default 0
        First sample of the metrics window.
    divergence_bound : float, optional
        ``|y|`` beyond this stops the run; default ``1e6 * max(1, max|r|)``.
    engine : {"auto", "compiled", "python"}
        ``"auto"`` compiles when possible; ``"compiled"`` refuses otherwise.

    Returns
    -------
    SimulationResult

    Notes
    -----
    Plant and controller are reset first; their states afterwards are unspecified (the compiled
    engine works on copies).
    """
    owner = "simulate"
    if engine not in _ENGINES:
        raise ValidationError(f"engine of simulate must be one of {_ENGINES}; got {engine!r}")
    if not (callable(getattr(controller, "reset", None))
            and callable(getattr(controller, "step", None))):
        raise TypeError("controller of simulate must have reset() and step(reference_k, "
                        f"measurement_k); got {type(controller).__name__}")
    r, ts, d_in, d_out, y0, bound, k0 = _common(plant, reference, sample_time, controller,
                                                disturbance, initial_measurement,
                                                divergence_bound, start, owner)
    compiled = isinstance(plant, CompiledPlant) and _is_builtin(controller)
    if engine == "compiled" and not compiled:
        raise ValidationError("engine='compiled' of simulate needs a CompiledPlant and a built-in "
                              f"controller; got {type(plant).__name__} and "
                              f"{type(controller).__name__}")
    if engine == "python":
        compiled = False
    plant.reset()
    controller.reset()
    n = r.size
    u = np.full(n, np.nan)
    y = np.full(n, np.nan)
    if compiled:
        kern = plant.kernel()
        ff, has_pid, params, pid_state = _loop_spec(controller, r)
        done = _kc.closed_loop_run(kern.step, kern.params, kern.initial_state.copy(), r, ff,
                                   d_in, d_out, plant.measurement_noise(n), y0, has_pid, params,
                                   pid_state, bound, u, y)
    else:
        done = _python_loop(plant, controller, r, d_in, d_out, y0, bound, u, y)
    diverged = done < n
    e = r - y
    if diverged:
        metrics = {name: np.inf for name in _METRIC_NAMES}
    else:
        metrics = tracking_metrics(e, r, k0)
    return SimulationResult(
        t=np.arange(n) * ts, reference=r, u=u, y=y, e=e, metrics=metrics, sample_time=ts,
        start=k0, input_disturbance=d_in, output_disturbance=d_out, diverged=bool(diverged),
        n_completed=int(done), engine="compiled" if compiled else "python",
        input_unit=getattr(plant, "input_unit", ""), output_unit=getattr(plant, "output_unit", ""))


def _python_loop(plant, controller, r, d_in, d_out, y0, bound, u, y) -> int:
    """The loop of the module docstring over ``controller.step`` and ``plant.step``."""
    ym = y0
    for k in range(r.size):
        uk = float(controller.step(r[k], ym))
        yk = float(plant.step(uk + d_in[k])) + d_out[k]
        u[k] = uk
        y[k] = yk
        if not (math.isfinite(uk) and math.isfinite(yk) and abs(yk) <= bound):
            return k
        ym = yk
    return r.size


# -- batched over gains ---------------------------------------------------------------------
def _gains(gains, owner: str) -> np.ndarray:
    return as_matrix(gains, "gains", owner, columns=3, allow_row=True,
                     shape_rule="(m, 3) with m >= 1 ([kp, ki, kd] rows)")


def simulate_gains(plant, controller: PID | HybridController, reference, gains,
                   disturbance=None, *, sample_time: float | None = None,
                   initial_measurement: float | None = None, start: int = 0,
                   divergence_bound: float | None = None,
                   return_signals: bool = False) -> BatchSimulationResult:
    """Simulate ``m`` PID gain sets (rows of ``gains``) in one compiled call.

    Each particle is exactly ``simulate(plant, controller.with_gains(*gains[j]), reference,
    disturbance, ...)`` (bitwise the same u and y), with the plant's measurement noise drawn
    once and shared by all particles (common random numbers). Particles share no writable
    state, so a diverging one (flagged, ``mse = inf``) cannot affect the others. Compiled runs
    split the particles into ``min(m, os.cpu_count())`` contiguous chunks, each one compiled
    call in its own thread (the kernels release the GIL).

    Parameters
    ----------
    plant : Plant
        A :class:`CompiledPlant` runs compiled; any other plant runs one Python loop per
        particle (same results, much slower).
    controller : PID or HybridController
        The template: form, limits, anti-windup and (hybrid) feedforward; its gains are ignored.
    reference, disturbance, sample_time, initial_measurement, start, divergence_bound
        As in :func:`simulate`; the MSE window is ``k >= start``.
    gains : array_like, shape (m, 3)
        ``[kp, ki, kd]`` per particle (a single row of 3 is accepted).
    return_signals : bool, default False
        Also return ``u`` and ``y`` of every particle, shape ``(m, N)``.

    Returns
    -------
    BatchSimulationResult
    """
    owner = "simulate_gains"
    if not isinstance(controller, (PID, HybridController)):
        raise TypeError("controller of simulate_gains must be a PID or HybridController "
                        f"template; got {type(controller).__name__}")
    g = _gains(gains, owner)
    r, ts, d_in, d_out, y0, bound, k0 = _common(plant, reference, sample_time, controller,
                                                disturbance, initial_measurement,
                                                divergence_bound, start, owner)
    m, n = g.shape[0], r.size
    ff, _, template, _ = _loop_spec(controller, r)
    params = np.repeat(template[None, :], m, axis=0)
    params[:, :3] = g
    pid_states = np.zeros((m, _kc.PID_NSTATE))
    n_done = np.empty(m, dtype=np.int64)
    u = y = None
    if isinstance(plant, CompiledPlant):
        plant.reset()
        kern = plant.kernel()
        states = np.repeat(kern.initial_state[None, :], m, axis=0)
        noise = plant.measurement_noise(n)
        common = (kern.step, kern.params)
        loop_in = (r, ff, d_in, d_out, noise, y0)
        if return_signals:
            u = np.full((m, n), np.nan)
            y = np.full((m, n), np.nan)
            _in_threads(m, lambda a, b: _kc.batch_signals_run(
                *common, states[a:b], *loop_in, params[a:b], pid_states[a:b], bound, u[a:b],
                y[a:b], n_done[a:b]))
            mse = np.array([_kc.mean_squared_error_run(r, y[j], k0) if n_done[j] == n
                            else np.inf for j in range(m)])
        else:
            mse = np.empty(m)
            _in_threads(m, lambda a, b: _kc.batch_mse_run(
                *common, states[a:b], *loop_in, params[a:b], pid_states[a:b], bound, k0,
                mse[a:b], n_done[a:b]))
    else:
        runs = [simulate(plant, _with_gains(controller, row), r, disturbance, sample_time=ts,
                         initial_measurement=y0, start=k0, divergence_bound=bound)
                for row in g]
        n_done[:] = [run.n_completed for run in runs]
        mse = np.array([_kc.mean_squared_error_run(r, run.y, k0) if not run.diverged
                        else np.inf for run in runs])
        if return_signals:
            u = np.array([run.u for run in runs])
            y = np.array([run.y for run in runs])
    return BatchSimulationResult(gains=g, mse=mse, diverged=n_done < n, n_completed=n_done,
                                 u=u, y=y)


def _in_threads(m: int, run_chunk) -> None:
    """``run_chunk(a, b)`` over contiguous chunks of ``range(m)``, one thread per chunk."""
    n_chunks = max(1, min(m, os.cpu_count() or 1))
    edges = np.linspace(0, m, n_chunks + 1).round().astype(int)
    if n_chunks == 1:
        run_chunk(0, m)
        return
    with ThreadPoolExecutor(n_chunks) as pool:
        for f in [pool.submit(run_chunk, int(a), int(b)) for a, b in zip(edges, edges[1:])]:
            f.result()


def _with_gains(controller: PID | HybridController, row: np.ndarray):
    return controller.with_gains(float(row[0]), float(row[1]), float(row[2]))
