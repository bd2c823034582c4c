"""Fixed vs adaptive inverse on a drifting MSMA actuator (issue 16, THEORY.md section 13).

The starting inverse comes from the identification route (the controller sees only plant
I/O): ``identification_excitation`` -> ``record`` -> ``identify_inverse`` on
``MSMAActuator(seed=1)``. The tracked actuator is ``msma_temperature_drift``: the
``temperature_factor`` ramps 1.0 -> 0.85 over the ``PERIODS`` reference periods (a staircase
of ``STEPS`` steps, in the compiled loop), and for the no-drift baseline the constant actuator.
The reference ``0.45 - 0.35 cos(2 pi f t)`` mm stays in [0.1, 0.8] mm, reachable at 0.85.
Printed: error rate (%) over the last 5 periods, fixed and adaptive, open loop and hybrid
(``PID(0.3, 200, 0)``), and the ratios adaptive / fixed (targets: <= 0.5 with drift, <= 1.1
without).

Run: ``PYTHONPATH=src python examples/adaptive_drift.py [OPERATORS]``.
"""

from __future__ import annotations

import sys

import hystcomp as hc
from hystcomp.control import AdaptiveInverseFeedforward
from hystcomp.experiments import identification_excitation, identify_inverse, record
from hystcomp.plants import msma_temperature_drift, ramp_schedule

FREQUENCY = 2.0
PERIODS = 20
STEPS = 6
OPTIONS = dict(forgetting_factor=0.9999, u_min=0.0, u_max=0.7, output_band=(0.03, 0.82),
               initial_covariance=1e-2, dead_zone=2e-3)


def compare(operators: int = 30, periods: int = PERIODS) -> dict:
    """Error rates over the last 5 periods: {scenario: {controller: percent}}."""
    ident = hc.MSMAActuator(seed=1)
    ts = ident.sample_time
    data = record(ident, identification_excitation(ident.input_range, ts))
    inverse = identify_inverse(data, n_operators=operators, solver="seminormal").model
    n = int(round(periods / FREQUENCY / ts))
    ref = hc.signals.one_sided_sinusoid(0.35, FREQUENCY, ts, periods / FREQUENCY, offset=0.45)
    start = n - int(round(5 / FREQUENCY / ts))
    factors, starts = ramp_schedule(1.0, 0.85, 0, n, STEPS)
    plants = {"drift": lambda: msma_temperature_drift(factors, starts, seed=2),
              "no drift": lambda: hc.MSMAActuator(seed=2)}
    pid = hc.PID(0.3, 200.0, 0.0, ts)
    controllers = {
        "fixed open loop": lambda: hc.InverseFeedforward(inverse),
        "adaptive open loop": lambda: AdaptiveInverseFeedforward(inverse, **OPTIONS),
        "fixed hybrid": lambda: hc.HybridController(inverse, pid, u_min=0.0, u_max=0.7),
        "adaptive hybrid": lambda: hc.HybridController(
            AdaptiveInverseFeedforward(inverse, **OPTIONS), pid, u_min=0.0, u_max=0.7)}
    return {s: {c: hc.simulate(mk_p(), mk_c(), ref, start=start).metrics["error_rate_percent"]
                for c, mk_c in controllers.items()} for s, mk_p in plants.items()}


def main() -> None:
    ops = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    res = compare(ops)
    print(f"{ops} stop operators, {PERIODS} periods at {FREQUENCY:g} Hz, error rate over the "
          "last 5 periods (%)")
    for scenario, rates in res.items():
        for loop in ("open loop", "hybrid"):
            f, a = rates[f"fixed {loop}"], rates[f"adaptive {loop}"]
            print(f"{scenario:9s} {loop:10s} fixed {f:8.3f}  adaptive {a:8.3f}  ratio {a / f:6.3f}")


if __name__ == "__main__":
    main()
