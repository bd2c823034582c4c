"""Reproduction section ``rates``: tracking error against the reference's rate on the MSMA
actuator with its optional rate dependence (issue 23, :ref:`theory §19 <theory-19>`).

The plant is the reproduction's MSMA (same ``[plant]`` settings and noise seed) with
``rate_weight`` (``[rates]``): its switching fields move outwards by ``rate_weight * |dB/dt|``.
Every model sees only that plant's input/output data: one training record
(:func:`~hystcomp.experiments.multirate_excitation` at ``identification_frequencies``) and one
validation record (at ``validation_frequencies``), none at a tracked rate. Compared:

* **paper**: the paper's direct stop-operator inverse (``n_operators``, the identification
  settings of the main table otherwise), fitted to the training record's first (slowest)
  segment decimated by ``static_decimation``, as the paper fits it to its 2 Hz experiment;
* **static**: the best rate-independent family of ``static_candidates``, fitted to the same
  samples (a static model needs no sample time, and fitted to the fast segments it would
  take the loops the lags open for hysteresis);
* **rate_aware**: the best family of ``rate_candidates`` (models with dynamics or
  rate-dependent thresholds at the record's sample time), fitted to the whole record; a
  family whose fit takes a ``static`` model (``hammerstein-static``, ``hammerstein-lag``) is
  fitted over the best static one, its linear dynamics (and input lag) only to the whole
  record.

Each family at its registry's quick size (:mod:`hystcomp.model_registry`); the best of a group
is the lowest free-run NRMSE of the output on the validation record. Each model is
compensated by its exact inverse (:class:`~hystcomp.control.InverseFeedforward`), open loop and
hybrid u = sat(H⁻¹[r] + PID(e)) (:func:`~hystcomp.problems.msma.make_hybrid`) with gains
set by ``hybrid_gains``: ``designed`` (the default) chooses each method's gains without the
plant, on the best identified model (the lowest validation NRMSE of both groups) standing in
for it (a :class:`~hystcomp.plants.PIPlant` over its kernel, the ``[plant]`` sensor noise
of another seed): of the ``[pid]`` hand-tuned gains scaled by :data:`KP_FACTORS` and
:data:`KI_FACTORS`, the lowest worst error rate over the tracked references
(:func:`design_gains`; the method whose model stands in sees only what its exact inverse
cannot do there, a command beyond the input range, and the noise its feedback adds);
``proportional`` runs the hand-tuned Kp alone, ``hand_tuned`` all three. Each runs on the
one-sided reference ``offset - amplitude cos(2 pi f t)`` of ``[reference]`` at each of
``frequencies``, ``periods`` periods, scored over the last one. The
figure of merit is the error rate, 100 max|e| / reference range (%), of the measured output.
With ``workers=2`` the section runs in the sections worker after ``compensators``
(:mod:`hystcomp.reproduce._worker`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control import InverseFeedforward
from ..control.replay import Replay
from ..datasets import Dataset
from ..errors import ConfigError, FitRejectedError
from ..experiments import identify_inverse, multirate_excitation, record
from ..identification.history import run_from
from ..loop import SimulationResult, simulate
from ..metrics import fit_metrics
from ..model_registry import families as registered_families
from ..model_registry import family
from ..plants import PIPlant
from ..problems.msma import make_hybrid, make_plant
from ..signals import Signal, one_sided_sinusoid
from .config import Rule

__all__ = ["RULES", "RatesSection", "run", "settings", "check", "check_note", "figure"]

NAME = "rates"
#: The compared compensators (keys of the results) and their labels.
METHODS = {"paper": "paper method", "static": "best static", "rate_aware": "best rate-aware"}
LOOPS = {"open_loop": "open loop", "hybrid": "hybrid"}
#: The rules of ``[rates] hybrid_gains`` (:func:`hybrid_gains`).
GAIN_RULES = ("designed", "proportional", "hand_tuned")
#: The gains the ``designed`` rule tries: the [pid] hand-tuned Kp times each of these, with
#: the hand-tuned Ki times each of :data:`KI_FACTORS` (Kd as hand-tuned).
KP_FACTORS = (0.0, 1 / 3, 1.0, 3.0)
KI_FACTORS = (0.0, 1.0)
_FREQUENCY = Rule(list, low=0, low_open=True)
_KEYS = {
    "frequencies": _FREQUENCY,
    "periods": Rule(int, low=2, high=1000),
    "identification_frequencies": _FREQUENCY,
    "identification_periods": Rule(int, low=2, high=100),
    "validation_frequencies": _FREQUENCY,
    "validation_periods": Rule(int, low=2, high=100),
    "n_operators": Rule(int, low=1, high=20000),
    "static_candidates": Rule(str),
    "rate_candidates": Rule(str),
    "static_decimation": Rule(int, low=1, high=100),
}
#: Config keys of the ``[rates]`` table (``[rates.quick]``: the quick run's values).
RULES: dict[str, Rule] = {
    f"{NAME}.rate_weight": Rule(float, low=0, high=1.0),
    **{f"{NAME}.{k}": r for k, r in _KEYS.items()},
    f"{NAME}.hybrid_gains": Rule(str),
    f"{NAME}.check_frequencies": _FREQUENCY,
    f"{NAME}.check_factor": Rule(float, low=1.0),
    **{f"{NAME}.quick.{k}": _KEYS[k] for k in ("periods", "n_operators", "static_candidates",
                                              "rate_candidates")},
}


def settings(cfg: dict[str, Any]) -> dict[str, Any]:
    """The ``[rates]`` values this run uses (``[rates.quick]`` over them when ``quick``)."""
    s = {k: v for k, v in cfg[NAME].items() if k != "quick"}
    if cfg["quick"]:
        s.update(cfg[NAME]["quick"])
    return s


def _groups(table: dict[str, Any]) -> dict[str, list[str]]:
    return {g: table[f"{g}_candidates"].split() for g in ("static", "rate")}


def check(cfg: dict[str, Any]) -> None:
    """The rules of the ``[rates]`` values beyond their types and ranges: candidates that
    are forward families serving as compensators (static ones without, rate-aware ones with a
    sample time), rates of at least 4 samples a period (20 for the records) and checked
    rates among the tracked ones, after the first."""
    ts = cfg["plant"]["sample_time"]
    forward = {f.name: f for f in registered_families().values()
               if f.role == "forward" and not f.not_a_compensator}
    for prefix, table in ((NAME, cfg[NAME]), (f"{NAME}.quick", cfg[NAME]["quick"])):
        for group, names in _groups(table).items():
            timed = group == "rate"
            ok = [n for n, f in forward.items() if ("timed" in f.tags) == timed]
            bad = [n for n in names if n not in ok]
            if not names or bad or len(set(names)) < len(names):
                raise ConfigError(f"config key {prefix}.{group}_candidates must be a "
                                  f"space-separated list of distinct families out of "
                                  f"{', '.join(ok)}; got {table[f'{group}_candidates']!r}")
    rc = cfg[NAME]
    for key, limit in (("frequencies", 0.25), ("identification_frequencies", 0.05),
                       ("validation_frequencies", 0.05)):
        fs = rc[key]
        if not fs or any(f * ts > limit for f in fs):
            raise ConfigError(f"config key {NAME}.{key} must be a non-empty list of rates of "
                              f"at least {1 / limit:g} samples a period at plant.sample_time "
                              f"= {ts!r} s (<= {limit / ts:g} Hz); got {fs!r}")
    if rc["hybrid_gains"] not in GAIN_RULES:
        raise ConfigError(f"config key {NAME}.hybrid_gains must be one of "
                          f"{', '.join(GAIN_RULES)}; got {rc['hybrid_gains']!r}")
    if not set(rc["check_frequencies"]) <= set(rc["frequencies"][1:]):
        raise ConfigError(f"config key {NAME}.check_frequencies must be rates of "
                          f"{NAME}.frequencies after the first ({rc['frequencies'][1:]!r}), "
                          f"each compared with the first; got {rc['check_frequencies']!r}")


@dataclass
class RatesSection:
    """What the ``rates`` section computed: the candidates' validation scores, the chosen
    families and every run keyed ``(method, loop, frequency)``."""

    settings: dict[str, Any]
    record_samples: dict[str, int]
    selection: dict[str, list[dict[str, Any]]]
    chosen: dict[str, str]
    simulations: dict[tuple[str, str, float], SimulationResult]
    seconds: float
    gains: dict[str, list[float]] | None = None

    @property
    def frequencies(self) -> list[float]:
        """The tracked rates (Hz), the first the one every figure is compared with."""
        return list(self.settings["frequencies"])

    def rate(self, method: str, loop: str, f: float) -> float:
        """Error rate (100 max|e| / reference range, %) of one run."""
        return self.simulations[(method, loop, f)].metrics["error_rate_percent"]

    def ratio(self, method: str, loop: str, f: float) -> float:
        """The run's error rate over the same method and loop's at the first frequency."""
        return self.rate(method, loop, f) / self.rate(method, loop, self.frequencies[0])

    def holds(self, method: str) -> bool:
        """Whether the method's hybrid at every ``check_frequencies`` rate is at most
        ``check_factor`` times its own figure at the first rate."""
        s = self.settings
        return all(self.ratio(method, "hybrid", f) <= s["check_factor"]
                   for f in s["check_frequencies"])

    def results(self) -> dict[str, Any]:
        """The section's entry in ``results.json``: error rates (%) by method, loop and rate
        (keys ``"1 Hz"`` ...), the hybrid's ratios to its first rate and the check."""
        def hz(f: float) -> str:
            return f"{f:g} Hz"

        s = self.settings
        rates = {m: {lp: {hz(f): self.rate(m, lp, f) for f in self.frequencies} for lp in LOOPS}
                 for m in METHODS}
        ratios = {m: {hz(f): self.ratio(m, "hybrid", f) for f in self.frequencies[1:]}
                  for m in METHODS}
        return {"settings": s, "error_rate_unit": "% of the reference range (100 max|e| / "
                "range), measured output", "record_samples": self.record_samples,
                "models": dict(self.chosen), "selection": self.selection,
                "hybrid_gains": self.gains,
                "error_rate_percent": rates, "hybrid_over_first_rate": ratios,
                "check": {"frequencies": s["check_frequencies"], "factor": s["check_factor"],
                          "holds": {m: self.holds(m) for m in METHODS}}}

    def report(self) -> list[str]:
        """The section of ``report.md``."""
        s = self.settings
        heads = " | ".join(f"{f:g} Hz" for f in self.frequencies)
        lines = ["## Rates: tracking error against the reference's rate", "",
                 f"MSMA with `rate_weight` {s['rate_weight']:g} s (switching fields move by "
                 "rate_weight |dB/dt|); error rate (100 max|e| / reference range, %, measured "
                 f"output) over the last of {s['periods']} periods at each rate; hybrid gains "
                 f"{self.gains_words()}.", "",
                 f"| method | loop | {heads} |", "|---|---|" + "---|" * len(self.frequencies)]
        for m, label in METHODS.items():
            name = self.chosen[m]
            for lp, loop in LOOPS.items():
                cells = " | ".join(f"{self.rate(m, lp, f):.2f} %" for f in self.frequencies)
                lines.append(f"| {label} ({name}) | {loop} | {cells} |")
        scores = "; ".join(f"{r['name']} {r['validation_nrmse_percent']:.3f} %"
                           for group in ("static", "rate_aware")
                           for r in self.selection[group])
        lines += ["", f"- **Models.** Fitted to one record of the plant "
                  f"({self.record_samples['training']} samples at "
                  f"{', '.join(f'{f:g}' for f in s['identification_frequencies'])} Hz; the "
                  f"paper method and the static families to every "
                  f"{s['static_decimation']}th sample of its "
                  f"{s['identification_frequencies'][0]:g} Hz segment of "
                  f"{self.record_samples['slow_segment']}), chosen "
                  f"by free-run NRMSE on another ({self.record_samples['validation']} samples "
                  f"at {', '.join(f'{f:g}' for f in s['validation_frequencies'])} Hz; "
                  f"% of its output range): {scores}. The paper method: "
                  f"{s['n_operators']} stop operators.",
                  f"- **Check.** {check_note(self)}", ""]
        return lines

    def gains_words(self) -> str:
        """The hybrid gains and the rule that set them, for the report."""
        rule = self.settings["hybrid_gains"]
        if rule != "designed":
            return {"proportional": "[pid] hand_tuned Kp alone (Ki = Kd = 0)",
                    "hand_tuned": "[pid] hand_tuned"}[rule]
        each = "; ".join(f"{METHODS[m]} [{', '.join(f'{g:.4g}' for g in self.gains[m])}]"
                         for m in METHODS)
        return (f"designed on the best identified model ({self.design_model}) standing in "
                f"for the plant, [Kp, Ki, Kd]: {each}")

    @property
    def design_model(self) -> str:
        """The family of the model the ``designed`` gains were chosen on."""
        return self.chosen[design_group(self.selection)]

    def summary(self) -> list[str]:
        """The section's lines of the command's output: each method's error rates (%) at
        every rate, open loop and hybrid, then the check."""
        lines = []
        for m, label in METHODS.items():
            for lp, loop in LOOPS.items():
                cells = "  ".join(f"{f:g} Hz {self.rate(m, lp, f):.2f}"
                                  for f in self.frequencies)
                lines.append(f"rates {label + ' (' + self.chosen[m] + ')':<36} {loop:<9} "
                             f"{cells}  (error rate, % of the reference range)")
        lines.append(f"rates check: {check_note(self)}")
        return lines


def check_note(section: RatesSection) -> str:
    """Whether each method's hybrid at the checked rates stays within ``check_factor`` times
    its own figure at the first rate, with the ratios it rests on."""
    s = section.settings
    first = section.frequencies[0]
    checked = " and ".join(f"{f:g}" for f in s["check_frequencies"])
    parts = []
    for m, label in METHODS.items():
        ratios = ", ".join(f"{section.ratio(m, 'hybrid', f):.3g}"
                           for f in s["check_frequencies"])
        verdict = "holds" if section.holds(m) else "fails"
        parts.append(f"{label} {verdict} ({ratios} times its "
                     f"{section.rate(m, 'hybrid', first):.2f} %)")
    lowest = []
    for f in s["check_frequencies"]:
        m = min(METHODS, key=lambda k: section.rate(k, "hybrid", f))
        lowest.append(f"{f:g} Hz {METHODS[m]} ({section.rate(m, 'hybrid', f):.2f} %)")
    return (f"hybrid at {checked} Hz <= {s['check_factor']:g} x its own {first:g} Hz error "
            f"rate: " + "; ".join(parts) + ". The lowest hybrid error rate there: "
            + ", ".join(lowest) + ".")


def design_group(selection: dict[str, list[dict[str, Any]]]) -> str:
    """The group (``static`` or ``rate_aware``) whose best model has the lower validation
    NRMSE: the model the ``designed`` gains are chosen on (``static`` on a tie)."""
    return min(("static", "rate_aware"),
               key=lambda g: selection[g][0]["validation_nrmse_percent"])


def hybrid_gains(cfg: dict[str, Any]) -> list[list[float]]:
    """The ``[Kp, Ki, Kd]`` a hybrid may run under ``[rates] hybrid_gains``: ``hand_tuned``
    the ``[pid]`` hand-tuned gains; ``proportional`` their Kp alone; ``designed`` the grid of
    :data:`KP_FACTORS` x :data:`KI_FACTORS` times them, those without the integral first,
    each by growing Kp (:func:`design_gains` keeps the first of equal costs)."""
    kp, ki, kd = cfg["pid"]["hand_tuned"]
    rule = cfg[NAME]["hybrid_gains"]
    if rule == "hand_tuned":
        return [[kp, ki, kd]]
    if rule == "proportional":
        return [[kp, 0.0, 0.0]]
    return [[a * kp, b * ki, kd] for b in KI_FACTORS for a in KP_FACTORS]


def design_gains(cfg: dict[str, Any], stand_in, runs, candidates: list[list[float]],
                 u_range: tuple[float, float]) -> list[float]:
    """The candidate gains whose hybrid has the lowest worst error rate over ``runs`` on
    ``stand_in()`` (a fresh plant each run), the first of equal costs kept.

    ``runs`` are ``(feedforward, reference, start)`` of one method at each tracked rate.
    """
    if len(candidates) == 1:
        return candidates[0]
    costs = [max(simulate(stand_in(), make_hybrid(cfg, ff, g, u_range), ref,
                          start=start).metrics["error_rate_percent"]
                 for ff, ref, start in runs) for g in candidates]
    return candidates[int(np.argmin(costs))]


def _score(model, data: Dataset) -> float:
    """Free-run NRMSE (%) of ``model``'s output from rest over ``data`` (of its output range)."""
    return fit_metrics(data.y, run_from(model, data.u, None))["nrmse_percent"]


def _best(names: list[str], training: Dataset, validation: Dataset, sample_time: float,
          static: tuple[str, Any, slice] | None = None
          ) -> tuple[str, Any, list[dict[str, Any]]]:
    """Each family of ``names`` fitted at its quick size to ``training`` (a timed family at
    ``sample_time``) and scored by :func:`_score` on ``validation``; the best (name, model)
    and the table, best first (a refused fit ranks last with its reason). ``static``:
    ``(family, model, rows)`` of the best static model and the samples it was fitted to; a
    fit that takes a ``static`` model runs over that model, or, when the family searches
    an input lag, refits that family at its quick size on those rows of each lagged
    input."""
    table, models = [], {}
    for name in names:
        fam = family(name)
        options = {fam.size: fam.quick_size, "input_unit": training.input_unit,
                   "output_unit": training.output_unit}
        if "timed" in fam.tags:
            options["sample_time"] = sample_time
        if static is not None and fam.fit_takes("static"):
            if fam.options.get("input_time_constant", 0.0) is None:
                options.update(base=static[0], static_size=family(static[0]).quick_size,
                               static_rows=static[2])
            else:
                options["static"] = static[1]
        try:
            models[name] = fam.fit_model(training.u, training.y, **options).model
        except FitRejectedError as exc:
            table.append({"name": name, "validation_nrmse_percent": math.inf,
                          "refused": str(exc)})
            continue
        table.append({"name": name, "validation_nrmse_percent": _score(models[name],
                                                                       validation)})
    table.sort(key=lambda row: row["validation_nrmse_percent"])
    if not models:
        raise FitRejectedError(f"rates section: every candidate of {names} was refused; "
                               f"{table[0]['refused']}")
    return table[0]["name"], models[table[0]["name"]], table


def _first_segment(data: Dataset, frequency: float, periods: int, sample_time: float
                   ) -> Dataset:
    """The samples of the first segment of a :func:`multirate_excitation` record (its
    ``periods`` periods at ``frequency``)."""
    n = int(round((periods / frequency) / sample_time))
    return Dataset(data.t[:n], data.u[:n], data.y[:n], input_unit=data.input_unit,
                   output_unit=data.output_unit, source=data.source)


def run(cfg: dict[str, Any], noise_seed: int) -> RatesSection:
    """Run the section (module docstring) on the effective configuration ``cfg``; the
    sensor noise of every record and run is seeded with ``noise_seed``. With one BLAS thread:
    its least-squares problems are small, and threaded they cost four times the CPU beside
    the paper chain (2.5 against 0.64 s of CPU measured on 2 loaded cores)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"):
        return _run(cfg, noise_seed)


def _run(cfg: dict[str, Any], noise_seed: int) -> RatesSection:
    t0 = time.perf_counter()
    s = settings(cfg)
    ts = cfg["plant"]["sample_time"]

    def plant():
        return make_plant(cfg, noise_seed, rate_weight=s["rate_weight"])

    u_range = plant().input_range

    def data(key: str) -> Dataset:
        ex = multirate_excitation(u_range, ts, frequencies=s[f"{key}_frequencies"],
                                  periods=s[f"{key}_periods"])
        return record(plant(), ex)

    training, validation = data("identification"), data("validation")
    slow = _first_segment(training, s["identification_frequencies"][0],
                          s["identification_periods"], ts)
    ic = cfg["identification"]
    step = s["static_decimation"]
    static_rows = slice(0, slow.u.size, step)
    slow_fit = Dataset(slow.t[static_rows], slow.u[static_rows], slow.y[static_rows],
                       input_unit=slow.input_unit, output_unit=slow.output_unit)
    paper = identify_inverse(slow_fit, n_operators=s["n_operators"], method=ic["method"],
                             solver=ic["solver"], monotone=ic["monotone"],
                             forgetting_factor=ic["forgetting_factor"],
                             initial_covariance=ic["initial_covariance"]).model
    groups = _groups(s)
    static, static_model, static_table = _best(groups["static"], slow_fit, validation, ts)
    rate, rate_model, rate_table = _best(groups["rate"], training, validation, ts,
                                         (static, static_model, static_rows))
    chosen = {"paper": "inverse-pi", "static": static, "rate_aware": rate}

    def feedforward(method: str, reference: np.ndarray) -> Replay:
        """The method's exact inverse, its commands over ``reference`` computed once for
        both loops."""
        if method == "paper":
            ff = InverseFeedforward(paper)
        else:
            ff = InverseFeedforward.from_model(static_model if method == "static"
                                               else rate_model)
        return Replay(ff, reference)

    rc = cfg["reference"]
    runs: dict[str, list[tuple[Replay, Signal, int]]] = {m: [] for m in METHODS}
    for f in s["frequencies"]:
        n = int(round(s["periods"] / f / ts))
        ref = one_sided_sinusoid(rc["amplitude"], f, ts, n * ts, offset=rc["offset"])
        ref = Signal(ref.t[:n], ref.values[:n])
        start = n - int(round(1.0 / f / ts))
        for m in METHODS:
            runs[m].append((feedforward(m, ref.values), ref, start))
    selection = {"static": static_table, "rate_aware": rate_table}
    design = {"static": static_model, "rate_aware": rate_model}[design_group(selection)]

    def stand_in():
        """The best identified model as the plant, with the [plant] sensor noise of another
        seed than the evaluation's."""
        return PIPlant(design, u_range, noise_rms=cfg["plant"]["noise_rms"],
                       seed=noise_seed + 1, sample_time=ts)

    candidates = hybrid_gains(cfg)
    gains = {m: [float(g) for g in design_gains(cfg, stand_in, runs[m], candidates, u_range)]
             for m in METHODS}
    sims: dict[tuple[str, str, float], SimulationResult] = {}
    for m in METHODS:
        for f, (ff, ref, start) in zip(s["frequencies"], runs[m]):
            for lp in LOOPS:
                ctl = make_hybrid(cfg, ff, gains[m], u_range) if lp == "hybrid" else ff
                sims[(m, lp, f)] = simulate(plant(), ctl, ref, start=start)
    return RatesSection(s, {"training": int(training.u.size), "slow_segment": int(slow.u.size),
                            "validation": int(validation.u.size)},
                        selection, chosen, sims, time.perf_counter() - t0, gains)


def figure(section: RatesSection):
    """Error rate against the reference's rate, open loop and hybrid, every method (log-log);
    a matplotlib ``Figure``."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fig = Figure(figsize=(8.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    fs = np.array(section.frequencies)
    for (m, label), colour in zip(METHODS.items(), ("r", "b", "g")):
        for lp, style in (("open_loop", "--"), ("hybrid", "-")):
            ax.plot(fs, [section.rate(m, lp, f) for f in fs], colour + style, marker="o",
                    ms=4, label=f"{label} ({section.chosen[m]}), {LOOPS[lp]}")
    s = section.settings
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(fs, [f"{f:g}" for f in fs])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("reference frequency [Hz]")
    ax.set_ylabel("error rate [% of the reference range]")
    ax.set_title(f"Rates: MSMA with rate_weight {s['rate_weight']:g} s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))
    return fig
