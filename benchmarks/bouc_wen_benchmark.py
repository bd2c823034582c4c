"""Benchmark: the Noel-Schoukens Bouc-Wen hysteresis benchmark, simulated here.

Run: ``PYTHONPATH=src python benchmarks/bouc_wen_benchmark.py [--seed 0] [--realisations 5]
[--periods 2] [--plays 10] [--degree 3] [--knots 16]``

Data (:func:`hystcomp.plants.bouc_wen_benchmark.benchmark_data`, seeded): the benchmark's
Bouc-Wen oscillator from its published equations and parameters (Noel & Schoukens,
"Hysteretic benchmark with a dynamic nonlinearity", Workshop on Nonlinear System
Identification Benchmarks, 2016) integrated by RK4 at 15 kHz and sampled at 750 Hz;
estimation: ``--realisations`` random-phase multisines of ``--periods`` periods of 8192
samples (5-150 Hz, 50 N RMS) back to back with 8e-3 mm output noise, the first period
not fitted; test (noise free): one steady-state multisine period of a new realisation and
the 40 N sweep of 20-50 Hz at 10 Hz/min from rest.

Models, all fitted on the estimation data in this run: the Duhem oscillator
(``duhem-oscillator``: m y'' + c y' + k y + z = u, dz/dt = f_s(z) dy/dt with the slope
functions f_+ and f_- on ``--knots`` hat functions over the start's force range, fitted by
simulation error from the PI oscillator's equation-error start), the hysteretic oscillator
(``hysteretic-oscillator``: m y'' + c y' + g(k y + PI[y]) = u, ``--plays`` plays, g an odd
polynomial of ``--degree``, fitted by simulation error from an equation-error least-squares
start), the same with g the identity (the PI force), the oscillator without the PI (linear),
and the static families pi and kp (u -> y, the best of them by estimation RMSE). Figure of
merit: the simulation RMSE (m) on each test set, the model seeing only the test input; the
test multisine is run for two periods from rest and scored on the second (steady state).
Baselines: predicting zero (the output's RMS) and dynoNet's published 4.52e-5 m on the test
multisine (Forgione & Piga, "dynoNet: a neural network architecture for learning dynamical
systems", Int. J. Adapt. Control Signal Process. 35(4), 2021).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine  # noqa: E402

from hystcomp.identification import (fit_duhem_oscillator,  # noqa: E402
                                     fit_hysteretic_oscillator, fit_pi, threshold_grid)
from hystcomp.identification.families import fit_kp  # noqa: E402
from hystcomp.identification.oscillator import _hat_basis, _smoothness  # noqa: E402
from hystcomp.models import (DuhemOscillatorModel, KPModel, PIModel,  # noqa: E402
                             hysteron_grid)
from hystcomp.models.oscillator import _output_map  # noqa: E402
from hystcomp.plants.bouc_wen_benchmark import (OVERSAMPLING, PARAMETERS,  # noqa: E402
                                                SAMPLE_RATE, benchmark_data,
                                                simulate_bouc_wen)
from scipy.optimize import least_squares, lsq_linear  # noqa: E402

#: dynoNet's test-multisine simulation RMSE, m (Forgione & Piga 2021).
DYNONET = 4.52e-5
#: The target of issue 23 for both test sets, m.
TARGET = 1e-5


def test_rmse(model, data) -> tuple[float, float]:
    """Simulation RMSE (m) of ``model`` on the test multisine (two periods from rest, the
    second scored) and on the sweep (from rest)."""
    period = data.u_ms.size
    y_ms = model(np.tile(data.u_ms, 2))[period:]
    y_sw = model(data.u_sweep)
    return (float(np.sqrt(np.mean((y_ms - data.y_ms) ** 2))),
            float(np.sqrt(np.mean((y_sw - data.y_sweep) ** 2))))


def force_floor(data, plays: int, levels: int, degree: int) -> tuple[float, float, float]:
    """RMS (N) of what least squares leaves of the benchmark's own hysteretic force z along
    its own displacement (the test multisine, noise free; the operators run over two periods,
    the second scored): ``k y + PI[y]`` with ``plays`` plays, ``k y + KP[y]`` on ``levels``
    levels (``levels (levels + 1) / 2`` ramp hysterons, any sign), and the oscillator's
    ``g(k y + PI[y])`` with g odd of ``degree`` (nonlinear least squares from the PI fit, g
    the identity). No model of these operators of the displacement fits the force better
    than this, whatever its dynamics."""
    n = data.y_ms.size
    y2 = np.tile(data.y_ms, 2)
    pi = PIModel.structure(threshold_grid(data.y_ms, plays)).regressors(y2)[n:]
    span = (1.01 * float(data.y_ms.min()), 1.01 * float(data.y_ms.max()))
    a, b, h = hysteron_grid(span, levels)
    ramps = KPModel(a, b, np.zeros(a.size), h, span).hysteron_outputs(y2)[n:]
    kp = np.column_stack((ramps, data.y_ms, np.ones(n)))
    fits = [Phi @ np.linalg.lstsq(Phi, data.z_ms, rcond=None)[0] for Phi in (pi, kp)]
    spring = pi[:, :-1]                         # y and the plays, the oscillator's w
    scale = np.mean(data.z_ms ** 2) ** np.arange(1, degree // 2 + 1)   # b_j = a_j W^(2j)
    x0 = np.concatenate((np.linalg.lstsq(spring, data.z_ms, rcond=None)[0],
                         np.zeros(scale.size)))
    m = spring.shape[1]
    fit = least_squares(lambda x: _output_map(spring @ x[:m], x[m:] / scale) - data.z_ms, x0,
                        x_scale="jac")
    return (*(float(np.sqrt(np.mean((f - data.z_ms) ** 2))) for f in fits),
            float(np.sqrt(np.mean(fit.fun ** 2))))


def duhem_floor(data, knots: int, smoothing: float) -> float:
    """RMS (N) of what least squares leaves of the benchmark's own force z along its own
    displacement with the Duhem operator of ``knots`` hat functions per slope function over
    z's range and 5 % beyond (the test multisine, noise free, run over two periods and the
    second scored): the equation error dz = f_s(z) dy per branch (bounded least squares,
    the fit's second-difference penalty of weight ``smoothing``), then the operator's output
    error in the knot values' logarithms. The operator integrates along the sampled y, which
    misses reversals inside a sample: a bound from above for the oscillator, whose z follows
    y between the samples."""
    n = data.y_ms.size
    y, z = data.y_ms, data.z_ms
    span = float(np.ptp(z))
    force_range = (float(z.min()) - 0.05 * span, float(z.max()) + 0.05 * span)
    dy, dz = np.diff(y), np.diff(z)
    basis = _hat_basis(0.5 * (z[1:] + z[:-1]), np.linspace(*force_range, knots)) * dy[:, None]
    d2 = _smoothness(knots)
    start = []
    for branch in (dy > 0, dy <= 0):
        w = smoothing * np.sqrt(branch.sum() / knots * np.mean(dy[branch] ** 2))
        start.append(lsq_linear(np.vstack((basis[branch], w * d2)),
                                np.concatenate((dz[branch], np.zeros(knots - 2))),
                                bounds=(1.0, np.inf)).x)
    weight = smoothing * np.sqrt(dy.size / knots * np.mean(dy ** 2))
    y2 = np.tile(y, 2)

    def residual(x):
        a_up, a_down = np.exp(x[:knots]), np.exp(x[knots:])
        op = DuhemOscillatorModel(1.0, 1.0, 1.0, a_up, a_down, force_range, 1.0 / SAMPLE_RATE)
        return np.concatenate((op.hysteretic_force(y2)[n:] - z, weight * (d2 @ a_up),
                               weight * (d2 @ a_down)))

    fit = least_squares(residual, np.log(np.concatenate(start)), x_scale=0.1)
    return float(np.sqrt(np.mean(fit.fun[:n] ** 2)))


def bouc_wen_feedforward(reference, substeps: int = 100) -> np.ndarray:
    """The benchmark's own inverse dynamics along ``reference`` (m, at 750 Hz):
    ``m y_d'' + c y_d' + k y_d + z[y_d]`` with the derivatives by the same central differences
    as the models' feedforward and z integrated along y_d from rest (``dz/dy = alpha - beta
    (gamma sign(y') z + delta |z|)``, Euler on ``substeps`` steps per sample): it shows what
    the differences and the reference's start leave of the tracking error."""
    m, c, k, alpha, beta, gamma, delta, _ = PARAMETERS
    z = np.zeros(reference.size)
    for i in range(1, reference.size):
        dy = (reference[i] - reference[i - 1]) / substeps
        zi = z[i - 1]
        for _ in range(substeps):
            zi += (alpha - beta * (gamma * np.sign(dy) * zi + delta * abs(zi))) * dy
        z[i] = zi
    v = np.gradient(reference, 1.0 / SAMPLE_RATE, edge_order=2)
    return m * np.gradient(v, 1.0 / SAMPLE_RATE, edge_order=2) + c * v + k * reference + z


def tracking_error(command, reference) -> float:
    """RMS tracking error (% of the reference's range) of the benchmark oscillator driven
    from rest by ``command`` (at 750 Hz, linear between samples on the fine grid, as the
    models assume), after the first 1000 samples (the reference's ramp from rest)."""
    f = 2 * OVERSAMPLING
    fine = np.interp(np.arange(f * (command.size - 1) + 1) / f, np.arange(command.size),
                     command)
    e = (simulate_bouc_wen(fine) - reference)[1000:]
    return float(100.0 * np.sqrt(np.mean(e ** 2)) / np.ptp(reference))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--realisations", type=int, default=5)
    ap.add_argument("--periods", type=int, default=2)
    ap.add_argument("--plays", type=int, default=10)
    ap.add_argument("--degree", type=int, default=3)
    ap.add_argument("--knots", type=int, default=16)
    args = ap.parse_args()
    print(machine())
    t0 = time.perf_counter()
    data = benchmark_data(args.seed, realisations=args.realisations, periods=args.periods)
    print(f"data: {data.u_est.size} estimation samples ({args.realisations} realisations x "
          f"{args.periods} periods), {data.u_ms.size} + {data.u_sweep.size} test samples, "
          f"simulated in {time.perf_counter() - t0:.1f} s")
    ts = 1.0 / SAMPLE_RATE
    duhem = fit_duhem_oscillator(data.u_est, data.y_est, n_knots=args.knots,
                                 n_operators=args.plays, sample_time=ts, warmup=data.warmup,
                                 check=False, input_unit="N", output_unit="m")
    rows = [(f"Duhem oscillator ({args.knots} knots)", duhem, test_rmse(duhem.model, data))]
    for label, plays, degree in (("hysteretic oscillator", args.plays, args.degree),
                                 ("PI oscillator", args.plays, 1), ("linear oscillator", 0, 1)):
        fit = fit_hysteretic_oscillator(data.u_est, data.y_est, n_operators=plays,
                                        degree=degree, sample_time=ts, warmup=data.warmup,
                                        check=False, input_unit="N", output_unit="m")
        rows.append((f"{label} ({plays} plays, degree {degree})" if plays else label, fit,
                     test_rmse(fit.model, data)))
    static = [(name, fit(data.u_est, data.y_est, start=data.warmup, check=False))
              for name, fit in (("pi", fit_pi), ("kp", fit_kp))]
    name, best = min(static, key=lambda s: s[1].metrics["rmse"])
    rows.append((f"best static family ({name}, u -> y)", best, test_rmse(best.model, data)))
    print(f"{'model':44s} {'fit s':>6s} {'est. RMSE':>10s} {'multisine':>10s} {'sweep':>10s}")
    for label, fit, (ms, sw) in rows:
        print(f"{label:44s} {fit.settings['fit_seconds']:6.2f} {fit.metrics['rmse']:10.3e} "
              f"{ms:10.3e} {sw:10.3e}")
    zero = (float(np.sqrt(np.mean(data.y_ms ** 2))), float(np.sqrt(np.mean(data.y_sweep ** 2))))
    print(f"{'zero prediction':44s} {'':6s} {'':10s} {zero[0]:10.3e} {zero[1]:10.3e}")
    print(f"{'dynoNet (Forgione & Piga 2021)':44s} {'':6s} {'':10s} {DYNONET:10.3e} "
          f"{'-':>10s}")
    for label, _, (ms, sw) in rows[:2]:
        print(f"target {TARGET:.0e} m on both test sets: "
              f"{'reached' if max(ms, sw) <= TARGET else 'not reached'} by the {label}: "
              f"{ms / DYNONET:.2f}x dynoNet's figure on the multisine")
    e_pi, e_kp, e_g = force_floor(data, args.plays, 24, args.degree)
    print(f"why: least squares leaves {e_pi:.1f} N RMS of the benchmark's own force z along its "
          f"own displacement with k y + PI[y] ({args.plays} plays), {e_kp:.1f} N with k y + KP[y] "
          f"(24 levels, 300 hysterons), {e_g:.1f} N with g(k y + PI[y]) (degree {args.degree}), "
          f"of z's {np.sqrt(np.mean(data.z_ms ** 2)):.1f} N RMS (test multisine, noise free); "
          f"the Duhem operator ({args.knots} knots, along the sampled y) leaves "
          f"{duhem_floor(data, args.knots, duhem.settings['smoothing']):.2f} N")
    print("feedforward on the benchmark oscillator, 1 mm sine references from rest (RMS tracking "
          "error, % of range):")
    t = np.arange(3000) * ts
    commands = (("Duhem oscillator", rows[0][1].model.feedforward),
                ("hysteretic oscillator", rows[1][1].model.feedforward),
                ("PI oscillator", rows[2][1].model.feedforward),
                ("linear oscillator", rows[3][1].model.feedforward),
                (f"static {name} inverse", lambda ref: best.model.inverse()(ref)),
                ("the benchmark's own equations", bouc_wen_feedforward))
    for f in (2.0, 10.0, 30.0):
        ref = 1e-3 * np.sin(np.pi * np.minimum(t, 1.0) / 2) ** 2 * np.sin(2 * np.pi * f * t)
        print(f"  {f:4.0f} Hz: " + ", ".join(f"{label} {tracking_error(c(ref), ref):.2f} %"
                                             for label, c in commands))
    m = duhem.model
    print(f"identified, {rows[0][0]}: m = {m.mass:.4g} kg, c = {m.damping:.4g} N s/m, "
          f"k = {m.stiffness:.4g} N/m, f_+ and f_- over [{m.force_range[0]:.4g}, "
          f"{m.force_range[1]:.4g}] N from {min(m.rising.min(), m.falling.min()):.4g} to "
          f"{max(m.rising.max(), m.falling.max()):.4g} N/m")
    for label, fit, _ in rows[1:3]:
        m = fit.model
        print(f"identified, {label}: m = {m.mass:.4g} kg, c = {m.damping:.4g} N s/m, "
              f"k = {m.stiffness:.4g} N/m, a = [{', '.join(f'{a:.4g}' for a in m.coefficients)}]")
    print("(true m = 2, c = 10, k = 5e4, and alpha = 5e4 in the hysteretic force: its slope "
          "dz/dy is 5e4 + 300 |z| N/m moving away from z = 0, 5e4 + 1900 |z| towards it)")


if __name__ == "__main__":
    main()
