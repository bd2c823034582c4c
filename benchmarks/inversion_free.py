"""Benchmark: streaming step cost of the inversion-free feedforward against the inverse
feedforward of the same forward model (issue 18: target within 2x).

Models: a classical PI model with 20 and with 200 play operators (decaying positive weights on
[0, 0.7), p0 = 0.2) and a KP model on a 36-level grid. For each: ``InverseFeedforward`` of the
model's exact inverse (``InverseFeedforward.from_model``; KP: its bisection ``inverse()``
from ``inverse_state()``) against
``InversionFreeFeedforward(model, K, substeps=n)`` for n = 1 and 4, at K = half the limit.

1. µs per ``step()`` from Python (checked), over a one-sided 1 Hz sinusoid, Ts = 1e-4 s.
2. ns per sample of the compiled command over the same reference (``signal``: the kernel
   stepped in one compiled loop, what ``simulate`` runs).

Run: ``PYTHONPATH=src python benchmarks/inversion_free.py``.
"""

from __future__ import annotations

import numpy as np

from _common import machine, median_time
from hystcomp.control import InverseFeedforward, InversionFreeFeedforward
from hystcomp.models import KPModel, PIModel
from hystcomp.models.preisach import hysteron_grid
from hystcomp.signals import one_sided_sinusoid

TS = 1e-4
RANGE = (0.0, 0.7)


def _models() -> dict:
    out = {}
    for n in (20, 200):
        r = np.linspace(0.0, 0.7, n, endpoint=False)
        out[f"PI n={n}"] = PIModel(0.2, r, 2.0 * np.exp(-4.0 * r) / n)
    alpha, beta, spacing = hysteron_grid(RANGE, 36)
    out[f"KP {alpha.size} cells"] = KPModel(alpha, beta, np.full(alpha.size, 1.0 / alpha.size),
                                            spacing, RANGE, linear=0.2)
    return out


def _inverse_ff(model) -> InverseFeedforward:
    if isinstance(model, PIModel):
        return InverseFeedforward.from_model(model)
    return InverseFeedforward(model.inverse(), initial_state=model.inverse_state())


def main() -> None:
    print(machine())
    ref = one_sided_sinusoid(0.4, 1.0, TS, 1.0, offset=0.05).values
    ref_list = [float(v) for v in ref]
    print(f"{'model':<18}{'controller':<26}{'µs/step()':>11}{'ratio':>8}"
          f"{'ns/sample':>12}{'ratio':>8}")
    for name, model in _models().items():
        base = _inverse_ff(model)
        rows = [("inverse feedforward", base)]
        for n in (1, 4):
            c = InversionFreeFeedforward(model, 1.0, sample_time=TS, input_range=RANGE,
                                         substeps=n)
            rows.append((f"inversion-free n={n}", c.with_gain(0.5 * c.gain_limit)))
        timings = []
        for label, c in rows:
            def stream(c=c):
                c.reset()
                for rk in ref_list:
                    c.step(rk)

            py = median_time(stream, repeats=3) / len(ref_list) * 1e6
            comp = median_time(lambda c=c: c.signal(ref), repeats=5) / ref.size * 1e9
            timings.append((label, py, comp))
        _, py0, comp0 = timings[0]
        for label, py, comp in timings:
            print(f"{name:<18}{label:<26}{py:>11.3f}{py / py0:>8.2f}{comp:>12.1f}"
                  f"{comp / comp0:>8.2f}")


if __name__ == "__main__":
    main()
