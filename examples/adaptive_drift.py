"""Fixed vs adaptive inverse on a drifting MSMA actuator (issue 16, THEORY.md section 13).

The starting inverse comes from the identification route (the controller sees only plant
I/O): ``identification_excitation`` -> ``record`` -> ``identify_inverse`` on
``MSMAActuator(seed=1)``. The tracked actuator is ``msma_temperature_drift``: the
``temperature_factor`` ramps 1.0 -> 0.85 over the ``PERIODS`` reference periods (a staircase
of ``STEPS`` steps, in the compiled loop), and for the no-drift baseline the constant actuator.
The reference ``0.45 - 0.35 cos(2 pi f t)`` mm stays in [0.1, 0.8] mm, reachable at 0.85.
Printed: error rate (%) over the last 5 periods, open loop and hybrid (``PID(0.3, 200, 0)``,
the same gains and the same identified inverse for every compensator), of the fixed inverse,
the output-error adaptive inverse (:class:`OutputErrorInverseFeedforward`, the default one)
and the direct-inverse RWLS (:class:`AdaptiveInverseFeedforward`), and the ratios adaptive /
fixed (targets: <= 0.5 with drift, <= 1.1 without).

The floor beside them, ``reidentified``: the fixed inverse of the same structure (as many
operators, the same loops and gains) identified afresh from the I/O of the actuator held at
the temperature of the last sample (0.875; 1.0 for the no-drift runs), on the
identification excitation followed by the fixed open loop's tracking command. An adaptation
that only tracked the drift, perfectly, would reach about this ratio; an adaptive ratio below it
comes from the adaptation acting as extra feedback on the output error.

Run: ``PYTHONPATH=src python examples/adaptive_drift.py [OPERATORS [KP KI]]`` (the PID gains
of the hybrid, default 0.3 and 200).
"""

from __future__ import annotations

import sys

import numpy as np

import hystcomp as hc
from hystcomp.control import AdaptiveInverseFeedforward, OutputErrorInverseFeedforward
from hystcomp.experiments import identification_excitation, identify_inverse, record
from hystcomp.plants import msma_temperature_drift, ramp_schedule
from hystcomp.signals import Signal

FREQUENCY = 2.0
PERIODS = 20
STEPS = 6
LIMITS = dict(u_min=0.0, u_max=0.7, output_band=(0.03, 0.82))
RWLS = dict(forgetting_factor=0.9999, initial_covariance=1e-2, dead_zone=2e-3, **LIMITS)
ADAPTIVE = {"adaptive": lambda inv: OutputErrorInverseFeedforward(inv, **LIMITS),
            "rwls": lambda inv: AdaptiveInverseFeedforward(inv, **RWLS)}


def reidentified(inverse, excitation: Signal, reference: Signal, factor: float,
                 operators: int):
    """The inverse identified from the actuator (seed 1) held at ``factor``: its response to
    ``excitation`` followed by the open-loop command of ``inverse`` for ``reference``."""
    def held():
        return msma_temperature_drift([factor], [0], seed=1)

    tracking = hc.simulate(held(), hc.InverseFeedforward(inverse), reference).u
    u = np.concatenate((excitation.values, tracking))
    ts = reference.t[1] - reference.t[0]
    data = record(held(), Signal(np.arange(u.size) * ts, u))
    return identify_inverse(data, n_operators=operators, solver="seminormal").model


def compare(operators: int = 30, periods: int = PERIODS, kp: float = 0.3,
            ki: float = 200.0) -> dict:
    """Error rates over the last 5 periods: {scenario: {controller: percent}}."""
    ident = hc.MSMAActuator(seed=1)
    ts = ident.sample_time
    excitation = identification_excitation(ident.input_range, ts)
    data = record(ident, excitation)
    inverse = identify_inverse(data, n_operators=operators, solver="seminormal").model
    n = int(round(periods / FREQUENCY / ts))
    ref = hc.signals.one_sided_sinusoid(0.35, FREQUENCY, ts, periods / FREQUENCY, offset=0.45)
    start = n - int(round(5 / FREQUENCY / ts))
    factors, starts = ramp_schedule(1.0, 0.85, 0, n, STEPS)
    plants = {"drift": lambda: msma_temperature_drift(factors, starts, seed=2),
              "no drift": lambda: hc.MSMAActuator(seed=2)}
    pid = hc.PID(kp, ki, 0.0, ts)
    final = float(factors[np.searchsorted(starts, n - 1, side="right") - 1])
    floors = {"drift": final, "no drift": 1.0}

    def loops(name: str, make) -> dict:
        return {f"{name} open loop": make,
                f"{name} hybrid": lambda: hc.HybridController(make(), pid, u_min=0.0,
                                                              u_max=0.7)}

    out = {}
    for s, mk_p in plants.items():
        refit = reidentified(inverse, excitation, ref, floors[s], operators)
        controllers = {**loops("fixed", lambda: hc.InverseFeedforward(inverse)),
                       **loops("reidentified", lambda: hc.InverseFeedforward(refit))}
        for name, make in ADAPTIVE.items():
            controllers.update(loops(name, lambda make=make: make(inverse)))
        out[s] = {c: hc.simulate(mk_p(), mk_c(), ref, start=start).metrics[
            "error_rate_percent"] for c, mk_c in controllers.items()}
    return out


def main() -> None:
    ops = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    kp, ki = (float(a) for a in sys.argv[2:4]) if len(sys.argv) > 3 else (0.3, 200.0)
    res = compare(ops, kp=kp, ki=ki)
    print(f"{ops} stop operators, {PERIODS} periods at {FREQUENCY:g} Hz, hybrid PID({kp:g}, "
          f"{ki:g}, 0), error rate over the last 5 periods (%)")
    for scenario, rates in res.items():
        for loop in ("open loop", "hybrid"):
            f = rates[f"fixed {loop}"]
            row = "  ".join(f"{name} {rates[f'{name} {loop}']:7.3f} (ratio "
                            f"{rates[f'{name} {loop}'] / f:5.3f})" for name in ("reidentified", *ADAPTIVE))
            print(f"{scenario:9s} {loop:10s} fixed {f:7.3f}  {row}")


if __name__ == "__main__":
    main()
