"""Configuration of the paper reproduction: a TOML file shipped with the package, overridable.

The shipped ``default.toml`` defines every key, its type and default; :func:`load_config`
overlays a user file on it and refuses unknown keys, wrong types and out-of-range values before
any work starts, naming the key (``ConfigError``).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .._limits import check_memory, fit_bytes, signal_bytes
from .._textio import read_toml
from ..errors import ConfigError, SizeLimitError

__all__ = ["load_config", "default_config", "RULES"]


@dataclass(frozen=True)
class Rule:
    """Constraint of one config value: its type and (for numbers) an inclusive/exclusive range,
    or (for strings) the allowed choices."""

    kind: type
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None  # for lists of numbers

    def describe(self) -> str:
        name = {int: "an integer", float: "a number", bool: "true or false", str: "a string",
                list: "a list of numbers"}[self.kind]
        if self.length is not None:
            name = f"a list of {self.length} numbers"
        parts = [name]
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"<= {self.high:g}")
        if self.choices:
            parts.append("one of " + ", ".join(repr(c) for c in self.choices))
        return " ".join(parts)

    def check(self, key: str, value: Any) -> Any:
        def fail():
            raise ConfigError(f"config key {key} must be {self.describe()}; got {value!r}")

        if self.kind is bool:
            if not isinstance(value, bool):
                fail()
            return value
        if self.kind is str:
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                fail()
            return value
        if self.kind is list:
            if not isinstance(value, list) or (self.length is not None and len(value) != self.length):
                fail()
            return [self._number(key, v, float, fail) for v in value]
        return self._number(key, value, self.kind, fail)

    def _number(self, key, value, kind, fail):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail()
        if kind is int and not isinstance(value, int):
            fail()
        v = kind(value)
        if not math.isfinite(v):
            fail()
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            fail()
        if self.high is not None and v > self.high:
            fail()
        return v


def _pos(kind=float):
    return Rule(kind, low=0, low_open=True)


def _nonneg(kind=float):
    return Rule(kind, low=0)


RULES: dict[str, Rule] = {
    "seed": _nonneg(int),
    "quick": Rule(bool),
    "plant.sample_time": _pos(),
    "plant.noise_rms": _nonneg(),
    "plant.coil_time_constant": _nonneg(),
    "plant.mechanics": Rule(bool),
    "identification.n_operators": Rule(int, low=1, high=20000),
    "identification.excitation_periods": Rule(int, low=1),
    "identification.excitation_frequency": _pos(),
    "identification.excitation_floor": Rule(float, low=0, high=1),
    "identification.forgetting_factor": Rule(float, low=0, low_open=True, high=1),
    "identification.initial_covariance": _pos(),
    "identification.method": Rule(str, choices=("batch", "recursive")),
    "identification.solver": Rule(str, choices=("qr", "seminormal")),
    "identification.monotone": Rule(bool),
    "reference.amplitude": _pos(),
    "reference.offset": _nonneg(),
    "reference.frequency": _pos(),
    "reference.samples": Rule(int, low=10),
    "interference.amplitude": _nonneg(),
    "interference.hold_time": _pos(),
    "pid.hand_tuned": Rule(list, length=3),
    "pid.form": Rule(str, choices=("positional", "incremental")),
    "metrics.skip_periods": _nonneg(),
    "tuning.n_particles": Rule(int, low=2, high=1000),
    "tuning.max_iter": Rule(int, low=1, high=100000),
    "tuning.init_spread": _pos(),
    "tuning.bounds_low": Rule(list, length=3),
    "tuning.bounds_high": Rule(list, length=3),
    "quick_overrides.identification_n_operators": Rule(int, low=1, high=20000),
    "quick_overrides.reference_samples": Rule(int, low=10),
    "quick_overrides.tuning_max_iter": Rule(int, low=1),
    "drift.n_operators": Rule(int, low=1, high=2000),
    "drift.final_factor": Rule(float, low=0, low_open=True, high=1),
    "drift.steps": Rule(int, low=1),
    "drift.periods": _pos(),
    "drift.frequency": _pos(),
    "drift.amplitude": _pos(),
    "drift.offset": _nonneg(),
    "drift.window_periods": _pos(),
    "drift.step_size": Rule(float, low=0, low_open=True, high=1.99),
    "drift.error_filter": _nonneg(),
    "drift.hybrid_step_size": Rule(float, low=0, low_open=True, high=1.99),
    "drift.hybrid_error_filter": _nonneg(),
    "quick_overrides.drift_periods": _pos(),
}


def _section_rules() -> dict[str, Rule]:
    """The keys of the extra sections, each defined in its own module."""
    from . import compensators, families

    return {**families.RULES, **compensators.RULES}


RULES.update(_section_rules())


def _flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for key, value in flat.items():
        node = tree
        *heads, last = key.split(".")
        for h in heads:
            node = node.setdefault(h, {})
        node[last] = value
    return tree


def default_config() -> dict[str, Any]:
    """The shipped defaults (``hystcomp/reproduce/default.toml``), validated."""
    text = resources.files(__package__).joinpath("default.toml").read_text(encoding="utf-8")
    return _validate(tomllib.loads(text), source="the shipped default.toml", require_all=True)


def _validate(tree: dict, source: str, require_all: bool = False) -> dict[str, Any]:
    flat = _flatten(tree)
    for key in flat:
        if key not in RULES:
            known = sorted({k.split(".")[0] for k in RULES})
            raise ConfigError(f"unknown config key {key} in {source} (sections: {', '.join(known)})")
    checked = {key: RULES[key].check(key, value) for key, value in flat.items()}
    if require_all:
        missing = sorted(set(RULES) - set(checked))
        if missing:
            raise ConfigError(f"{source} lacks config keys: {', '.join(missing)}")
    return _nest(checked)


def load_config(path: str | Path | None = None, **overrides: Any) -> dict[str, Any]:
    """Defaults overlaid with the TOML file ``path`` and keyword overrides (dotted keys as
    ``section__key``), all validated before any work starts.

    Raises
    ------
    ConfigError
        For an unreadable or malformed file, an unknown key, a wrong type or an out-of-range
        value; the message names the key.
    """
    flat = _flatten(default_config())
    if path is not None:
        p = Path(path)
        user = read_toml(p, "config file", ConfigError)
        flat.update(_flatten(_validate(user, source=str(p))))
    if overrides:
        extra = _nest({k.replace("__", "."): v for k, v in overrides.items()})
        flat.update(_flatten(_validate(extra, source="the overrides")))
    cfg = _nest(flat)
    _check_together(cfg)
    return copy.deepcopy(cfg)


def _check_together(cfg: dict[str, Any]) -> None:
    """The rules between keys, and the memory the study will need, on the values the run uses
    (``quick_overrides`` applied when ``quick`` is set)."""
    tc, ic, rc = cfg["tuning"], cfg["identification"], cfg["reference"]
    low, high = tc["bounds_low"], tc["bounds_high"]
    for i, (lo, hi) in enumerate(zip(low, high)):
        if not lo < hi:
            raise ConfigError(f"config key tuning.bounds_low[{i}] must be < tuning.bounds_high[{i}]; "
                              f"got {lo!r} and {hi!r}")
    for i, g in enumerate(cfg["pid"]["hand_tuned"]):
        if not low[i] <= g <= high[i]:
            raise ConfigError(f"config key pid.hand_tuned[{i}] must lie inside the tuning bounds "
                              f"[{low[i]!r}, {high[i]!r}] (the swarms start there); got {g!r}")
    if tc["n_particles"] % 2:
        raise ConfigError(f"config key tuning.n_particles must be even (the crossover PSO splits "
                          f"the swarm into two halves); got {tc['n_particles']}")
    if ic["excitation_periods"] < 2:
        raise ConfigError(f"config key identification.excitation_periods must be >= 2 (two full "
                          f"periods trace the major loop first); got {ic['excitation_periods']}")
    from . import families

    families.check(cfg)
    quick = cfg["quick_overrides"] if cfg["quick"] else None
    samples = quick["reference_samples"] if quick else rc["samples"]
    n_ops = quick["identification_n_operators"] if quick else ic["n_operators"]
    ts = cfg["plant"]["sample_time"]
    skip = cfg["metrics"]["skip_periods"] / rc["frequency"] / ts
    if not skip < samples - 1:
        raise ConfigError(f"config key metrics.skip_periods leaves no samples to evaluate: "
                          f"{cfg['metrics']['skip_periods']!r} periods of {rc['frequency']!r} Hz "
                          f"are {skip:.4g} samples of the {samples}-sample reference")
    for key, f in (("identification.excitation_frequency", ic["excitation_frequency"]),
                   ("reference.frequency", rc["frequency"])):
        if not f * ts <= 0.25:
            raise ConfigError(f"config keys {key} and plant.sample_time must give at least 4 "
                              f"samples a period; got {f!r} Hz and {ts!r} s")
    if not cfg["interference"]["hold_time"] >= ts:
        raise ConfigError(f"config key interference.hold_time must be >= plant.sample_time = "
                          f"{ts!r} (one random knot per sample at most); got "
                          f"{cfg['interference']['hold_time']!r}")
    dc = cfg["drift"]
    drift_periods = quick["drift_periods"] if quick else dc["periods"]
    if not dc["window_periods"] < drift_periods:
        raise ConfigError(f"config key drift.window_periods must be < the drift run's "
                          f"{drift_periods!r} periods; got {dc['window_periods']!r}")
    if not dc["steps"] < drift_periods / dc["frequency"] / ts:
        raise ConfigError(f"config key drift.steps must be fewer than the drift run's samples; "
                          f"got {dc['steps']!r}")
    excitation = ic["excitation_periods"] / ic["excitation_frequency"] / ts
    needed = (fit_bytes(excitation, n_ops) + signal_bytes(excitation)
              + signal_bytes(samples, tc["n_particles"]))
    try:
        check_memory(needed, f"the configured study ({excitation:.3g} excitation samples x "
                             f"{n_ops} operators, {samples} reference samples x "
                             f"{tc['n_particles']} particles)")
    except SizeLimitError as exc:
        raise ConfigError(str(exc)) from None
