"""Benchmark of the control layer.

1. µs per streaming ``HybridController.step`` from Python with a 2000-stop-operator inverse
   (baseline: the same step written with numpy per sample).
2. Particle-samples per second of the batched closed loop ``simulate_gains`` against the plant's
   own batch ``simulate`` (the cost floor per sample) and against a per-particle Python loop over
   ``controller.step`` / ``plant.step``, all measured in this run.

Plant: ``hystcomp.plants.MSMAActuator()`` when available, else the static PI stand-in of
``tests/_plants_for_tests.py`` (200 play operators).
Run: ``PYTHONPATH=src python benchmarks/control.py``.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

from hystcomp.control import PID, HybridController
from hystcomp.models import StopPIModel
from hystcomp.simulate import simulate_gains

REPEATS = 5


def _median_time(fn, repeats: int = REPEATS) -> float:
    fn()  # warm-up (compilation)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _plant():
    try:
        from hystcomp.plants import MSMAActuator
        return MSMAActuator(), "MSMAActuator()"
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        from _plants_for_tests import StaticPIPlant, demo_model
        return (StaticPIPlant(demo_model(200), input_range=(0.0, 2.0)),
                "static PI stand-in, 200 play operators")


def bench_streaming(n_ops: int = 2000, n_steps: int = 20000) -> None:
    r = np.linspace(0.0, 1.0, n_ops, endpoint=False)
    model = StopPIModel(1.2, r, np.full(n_ops, 0.5 / n_ops))
    hyb = HybridController(model, PID(0.0161, 0.00004, 0.0242, 1e-4), u_min=0.0, u_max=2.0)
    t = np.arange(n_steps) * 1e-4
    ref = [float(v) for v in 0.5 * (1 - np.cos(2 * np.pi * 5 * t))]

    def stream():
        hyb.reset()
        y = 0.0
        for rk in ref:
            y = 0.9 * hyb.step(rk, y)

    thr, w, a, c = model.thresholds, model.weights, model.linear_weight, model.offset

    def numpy_stream():
        e = np.zeros(n_ops)
        x_prev, integ, e_prev, y = 0.0, 0.0, 0.0, 0.0
        for rk in ref[: n_steps // 10]:
            e = np.clip(rk - x_prev + e, -thr, thr)
            x_prev = rk
            ff = a * rk + float(w @ e) + c
            err = rk - y
            integ += 0.00004 * 1e-4 * err
            u = min(2.0, max(0.0, ff + 0.0161 * err + integ + 0.0242 / 1e-4 * (err - e_prev)))
            e_prev = err
            y = 0.9 * u

    t_fast = _median_time(stream) / n_steps * 1e6
    t_np = _median_time(numpy_stream) / (n_steps // 10) * 1e6
    print(f"streaming HybridController.step, {n_ops} stop operators, {n_steps} steps:")
    print(f"  {t_fast:8.2f} µs/step   (target <= 10 µs)")
    print(f"  {t_np:8.2f} µs/step   numpy per-step baseline  -> {t_np / t_fast:.1f}x faster")


def bench_batch(m: int = 32, n: int = 5000, m_python: int = 2) -> None:
    plant, label = _plant()
    ts = 1e-4
    t = np.arange(n) * ts
    lo, hi = plant.input_range
    ref = 0.5 * (1 - np.cos(2 * np.pi * 5 * t)) * 0.8
    model = getattr(plant, "model", None)
    inverse = model.inverse().to_stop() if model is not None else None
    if inverse is None:  # MSMA: a rough inverse is enough for timing
        inverse = StopPIModel(1.0, [0.0, 0.1], [0.0, 0.0])
    hyb = HybridController(inverse, PID(0.0161, 0.00004, 0.0242, ts), u_min=lo, u_max=hi)
    rng = np.random.default_rng(0)
    gains = rng.uniform([0.0, 0.0, 0.0], [0.5, 50.0, 1e-4], size=(m, 3))
    u_plant = hyb.feedforward.signal(ref)

    t_batch = _median_time(lambda: simulate_gains(plant, hyb, ref, gains))
    t_plant = _median_time(lambda: (plant.reset(), plant.simulate(u_plant)))

    def python_loop():
        for g in gains[:m_python]:
            c = hyb.with_gains(*g)
            c.reset()
            plant.reset()
            y = ref[0]
            for rk in ref:
                y = plant.step(c.step(rk, y))

    t_py = _median_time(python_loop, repeats=3)
    per_batch = t_batch / (m * n)
    per_plant = t_plant / n
    per_py = t_py / (m_python * n)
    print(f"batched closed loop, plant: {label}; {m} particles x {n} samples "
          f"(numba threads: {numba.get_num_threads()}):")
    print(f"  simulate_gains        {1 / per_batch:12.4g} particle-samples/s "
          f"({per_batch * 1e9:8.1f} ns each)")
    print(f"  plant.simulate        {1 / per_plant:12.4g} samples/s          "
          f"({per_plant * 1e9:8.1f} ns each) -> batch/plant cost ratio "
          f"{per_batch / per_plant:.2f} (target <= 1.5)")
    print(f"  Python loop of step() {1 / per_py:12.4g} particle-samples/s "
          f"({per_py * 1e9:8.1f} ns each, {m_python} particles) -> batch is "
          f"{per_py / per_batch:.0f}x faster (target >= 50x)")


def main() -> None:
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; Python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {numba.__version__}; median of {REPEATS} runs")
    bench_streaming()
    bench_batch()


if __name__ == "__main__":
    main()
