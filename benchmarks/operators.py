"""Operator-bank throughput: compiled kernels vs a numpy per-time-step loop, and step() latency
(the functional ``step(x, state)`` and the streaming object ``model.stream()``).

Run: ``python benchmarks/operators.py [--operators 2000] [--samples 100000]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import machine, median_time

from hystcomp import PIModel, PlayOperatorBank, StopPIModel


def numpy_pi_loop(x, r, w, p0):
    """Baseline: one vectorised numpy update of all operators per time step."""
    z = np.zeros(r.size)
    y = np.empty(x.size)
    for k in range(x.size):
        z = np.maximum(x[k] - r, np.minimum(x[k] + r, z))
        y[k] = p0 * x[k] + w @ z
    return y


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--operators", type=int, default=2000)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n, T = args.operators, args.samples
    rng = np.random.default_rng(0)
    r = np.linspace(0.0, 0.5, n, endpoint=False)
    w = rng.uniform(0.0, 1.0 / n, n)
    t = np.linspace(0.0, 20.0, T)
    x = 0.5 * (1 - np.cos(2 * np.pi * t)) * np.exp(-0.1 * t)
    play = PIModel(0.3, r, w)
    stop = play.to_stop()
    print(machine())
    print(f"{n} operators, {T} samples, median of {args.repeats} runs\n")

    ops = n * T
    t_play = median_time(lambda: play.run(x), args.repeats)
    t_stop = median_time(lambda: stop.run(x), args.repeats)
    n_np = min(T, 20_000)
    t_np = median_time(lambda: numpy_pi_loop(x[:n_np], r, w, 0.3), max(1, args.repeats // 2))
    ns = lambda sec, m: sec / (n * m) * 1e9  # noqa: E731
    print("PI model output (fused bank + weighted sum):")
    print(f"  compiled play form        {ns(t_play, T):6.3f} ns/operator-sample")
    print(f"  compiled stop form        {ns(t_stop, T):6.3f} ns/operator-sample")
    print(f"  numpy per-step loop       {ns(t_np, n_np):6.3f} ns/operator-sample "
          f"(on {n_np} samples)")
    print(f"  speed-up vs numpy loop    {ns(t_np, n_np) / ns(t_play, T):6.1f}x (play), "
          f"{ns(t_np, n_np) / ns(t_stop, T):.1f}x (stop)")

    bank = PlayOperatorBank(r)
    n_bank = min(T, 10_000)
    t_bank = median_time(lambda: bank.run(x[:n_bank]), args.repeats)
    print(f"\nBank with full output matrix (memory-bound, {n_bank} x {n} float64 written):")
    print(f"  compiled                  {ns(t_bank, n_bank):6.3f} ns/operator-sample")

    print("\nStreaming step() from Python, 2000-operator bank:")
    for label, obj in (("PlayOperatorBank.step", bank), ("PIModel.step", play),
                       ("StopPIModel.step", stop)):
        state = None
        obj.step(0.1, state)
        m = 20_000
        t0 = time.perf_counter()
        for k in range(m):
            _, state = obj.step(x[k % T], state)
        print(f"  {label:24s}  {(time.perf_counter() - t0) / m * 1e6:6.2f} us/step")
    xs = [float(v) for v in x[:20_000]]
    for label, model in (("PIModel.stream()", play), ("StopPIModel.stream()", stop)):
        stream = model.stream()
        for method in ("step", "step_unchecked"):
            step = getattr(stream, method)
            t0 = time.perf_counter()
            for v in xs:
                step(v)
            print(f"  {label + '.' + method:36s}  "
                  f"{(time.perf_counter() - t0) / len(xs) * 1e6:6.2f} us/step (state inside)")
    assert isinstance(stop, StopPIModel)
    del ops


if __name__ == "__main__":
    main()
