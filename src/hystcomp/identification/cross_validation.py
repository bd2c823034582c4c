"""Choosing a model family by what the model is for: blocked cross-validation, then a refit.

The fit window ``start <= k < stop`` is cut into ``n_blocks`` contiguous blocks. A block is
*informative* when the input moves in it (its range is at least :data:`MIN_BLOCK_RANGE` of the
window's input range): flat holds, where every family scores alike, are not used to rank. For
each informative block every candidate family is fitted on the longer contiguous remainder of the
window (the samples before the block, or those after it; the operators still run over the whole
record, from rest or from the history the fit estimated, :mod:`hystcomp.identification.history`)
and scored on the block, free-run from the same state, two ways:

* **forward**: the model's output over the measured input against the measured output,
  NRMSE in percent of the window's output range;
* **inverse**: the model's exact inverse, run from its matching state over the measured output,
  its command clipped to the window's input range (what a driver can apply), against the
  measured input, NRMSE in percent of the window's input range.

A family's score is the median over the informative blocks (one block whose remainder fits
poorly does not decide); a fit that fails on a block (its remainder leaves nothing to fit) or
an inverse that does not exist scores ``inf`` there. The block
fits are not checked (their scores say how they do); the refit of the winner is
(:func:`~hystcomp.identification.checks.check_fit`), and a refused refit passes the choice to
the next family.
For ``purpose="compensation"`` (the model feeds an inverse compensator: ``simulate``, ``tune``,
``export``) families are ranked by the inverse score, for ``"prediction"`` by the forward one;
families within :data:`TIE` (10 %) of the best score, which the median of a few blocks does
not tell apart, are ranked among themselves by the other score (:func:`rank`);
a family that is not a compensator (``not_a_compensator`` of
:class:`~hystcomp.model_registry.Family`: ``preisach``, whose inverse is a staircase) scores
``inf`` as an inverse for compensation, its reason in the table.
The winner is then refitted on the whole window, the model returned. Short windows (tens of
samples) get fewer operators (:func:`family_size`).

Timed records
-------------
Given the record's ``sample_time``, the families tagged ``timed`` (:func:`timed_families`:
creep, rate-dependent and Hammerstein models, which run at a sample time) take part too, fitted
at that sample time, and the blocks change in two ways (for every candidate alike, so the
scores compare):

* **holds**: a block where the input holds still is where creep shows, so each informative
  block is scored together with the uninformative blocks that follow it (its hold) instead of
  leaving them out;
* **several rates**: when the window holds loops at :data:`RATE_RATIO` or more apart
  (:func:`rate_segments`: the half-periods between the input's reversals, grouped by rate;
  steps and holds have no rate),
  the blocks are these rate segments, and each is scored after a fit on the longer contiguous
  remainder that holds no segment at its rate, so the ranking is on rates the fit did not see;
* **over-sampled records**: a ranking needs loops, not samples, so a record with more than
  :data:`SCORING_HALF_PERIOD` samples in a half-period of its fastest loop is ranked on every
  ``stride``-th sample (at ``stride`` times its sample time), the largest stride that keeps
  that many; the winner is refitted on every sample of the window. The table, the blocks and
  the rate segments are given in samples of the record (multiples of the stride, the last
  block ending at ``stop``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import as_float, as_int, as_signal, check_same_length
from ..errors import FitRejectedError, InversionError, ValidationError
from ..model_registry import families
from .checks import check_fit
from .fit import FitResult
from .history import history_inverse_state, history_state, run_from
from .selection import candidate_fits, check_candidates

__all__ = ["MIN_BLOCK_RANGE", "MIN_BLOCK_SAMPLES", "PURPOSES", "RATE_RATIO", "MIN_RATE_HALVES",
           "MIN_MOVING_FRACTION", "SCORING_HALF_PERIOD", "TIE", "FamilySelection",
           "block_scores", "family_size", "rank", "rate_segments", "select_family",
           "timed_families"]

#: Smallest input range of an informative block, as a fraction of the window's input range.
MIN_BLOCK_RANGE = 0.2
#: Smallest number of samples per block.
MIN_BLOCK_SAMPLES = 5
#: What the selected model is for, and the score that ranks for it.
PURPOSES = {"compensation": "inverse_nrmse_percent", "prediction": "forward_nrmse_percent"}
#: Loops are at different rates when their half-periods differ by this factor or more.
RATE_RATIO = 2.0
#: Fewest half-periods of a rate segment (a shorter run joins the segment before it).
MIN_RATE_HALVES = 4
#: Fewest samples of the fastest loop's half-period that the timed ranking keeps: a record
#: sampled finer is fitted and scored on every ``stride``-th sample (:func:`select_family`).
SCORING_HALF_PERIOD = 100
#: A half-period is a loop's (it has a rate) when the samples that carry half of its travel
#: are at least this fraction of it: 1/3 for a sine, 1/2 for a triangle, one sample per step
#: for a step-and-hold input, which has no rate.
MIN_MOVING_FRACTION = 0.1


def timed_families() -> list[str]:
    """Names of the families tagged ``"timed"`` in :mod:`hystcomp.model_registry` that have an
    inverse (registry order): the extra candidates of :func:`select_family` on a record with a
    sample time. A family without one (inverse kind ``"none"``, e.g. the hysteretic
    oscillator, a force-driven model inverted through its dynamics) has no inverse score."""
    return [name for name, fam in families().items()
            if "timed" in fam.tags and fam.inverse != "none"]


def _turning_points(x: np.ndarray, reversal: float) -> list[int]:
    """Indices of the extremes of ``x`` after which it moves back by ``reversal`` or more."""
    points: list[int] = []
    hi = lo = 0
    direction = 0
    for i in range(1, x.size):
        if x[i] > x[hi]:
            hi = i
        if x[i] < x[lo]:
            lo = i
        if direction >= 0 and x[hi] - x[i] >= reversal:
            points.append(hi)
            direction, lo = -1, i
        elif direction <= 0 and x[i] - x[lo] >= reversal:
            points.append(lo)
            direction, hi = 1, i
    return points


def _moving(x: np.ndarray, points: list[int]) -> np.ndarray:
    """Per half-period between consecutive ``points``: whether it is a loop's (it moves over
    :data:`MIN_MOVING_FRACTION` or more of its samples, counted as the fewest samples whose
    steps carry half of its travel) rather than steps and holds."""
    steps = np.abs(np.diff(x))
    out = np.empty(max(len(points) - 1, 0), dtype=bool)
    for j, (a, b) in enumerate(zip(points[:-1], points[1:])):
        d = np.sort(steps[a:b])[::-1]
        carry = int(np.searchsorted(np.cumsum(d), 0.5 * d.sum())) + 1
        out[j] = carry >= MIN_MOVING_FRACTION * (b - a)
    return out


def _apart(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two runs of half-periods are at rates :data:`RATE_RATIO` or more apart."""
    ratio = float(np.median(a)) / float(np.median(b))
    return not 1.0 / RATE_RATIO < ratio < RATE_RATIO


def rate_segments(u, start: int, stop: int, reversal: float) -> list[tuple[int, int, float]]:
    """Contiguous segments of ``start <= k < stop`` at one rate, as ``(a, b, half_period)``.

    The input's turning points (extremes after which it moves back by ``reversal`` or more)
    cut it into half-periods. Only a loop's half-period has a rate: one whose steps carry half
    of its travel in fewer than :data:`MIN_MOVING_FRACTION` of its samples is steps and holds
    (a step-and-hold record, whose times between reversals are numbers of holds), and joins
    the segment it is in without counting. Consecutive loop half-periods within
    :data:`RATE_RATIO` of the median of the current segment's stay in it; a run of fewer
    than :data:`MIN_RATE_HALVES` loop half-periods joins the segment before it, and so does a
    run whose median is within :data:`RATE_RATIO` of it. A segment starts at the turning
    point where its rate begins (the first at ``start``, the last ending at ``stop``);
    ``half_period`` is the median of its loop half-periods in samples (inf: none). One
    segment when the rate does not change (or there are too few reversals, or no loops).

    Examples
    --------
    >>> t = np.arange(4000) * 1e-3
    >>> u = np.where(t < 2, np.sin(2 * np.pi * 2 * t), np.sin(2 * np.pi * 10 * t))
    >>> [(a, b, h) for a, b, h in rate_segments(u, 0, 4000, 0.2)]
    [(0, 2025, 250.0), (2025, 4000, 50.0)]
    """
    x = np.asarray(u, dtype=np.float64)[start:stop]
    points = _turning_points(x, reversal)
    halves = np.diff(points)
    loop = _moving(x, points)
    groups: list[list[int]] = []   # indices into halves
    for j, h in enumerate(halves):
        rated = [i for i in groups[-1] if loop[i]] if groups else []
        if groups and (not loop[j] or not rated
                       or 1.0 / RATE_RATIO < h / float(np.median(halves[rated])) < RATE_RATIO):
            groups[-1].append(j)
        else:
            groups.append([j])
    # a segment is its loops: it starts at its first one, and holds only join the one before
    groups = [kept for g in groups if (kept := [i for i in g if loop[i]])]
    merged: list[list[int]] = []
    for g in groups:   # short runs join the segment before; then neighbours at one rate merge
        if merged and (len(g) < MIN_RATE_HALVES or len(merged[-1]) < MIN_RATE_HALVES
                       or not _apart(halves[merged[-1]], halves[g])):
            merged[-1].extend(g)
        else:
            merged.append(list(g))
    rated = halves[loop]
    if len(merged) < 2:
        return [(start, stop, float(np.median(rated)) if rated.size else math.inf)]
    edges = [start] + [start + points[g[0]] for g in merged[1:]] + [stop]
    return [(int(a), int(b), float(np.median(halves[g])))
            for a, b, g in zip(edges[:-1], edges[1:], merged)]


#: Relative margin within which two families' ranking scores are a tie (:func:`rank`).
TIE = 0.1


def rank(table: list[dict[str, Any]], purpose: str) -> list[dict[str, Any]]:
    """The rows of ``table`` best first for ``purpose``.

    With :math:`s` the score of ``purpose`` (:data:`PURPOSES`) and :math:`s^*` the smallest
    finite one, the rows with :math:`s \\le (1 + \\mathrm{TIE})\\,s^*` come first, ordered by
    the other score (then :math:`s`); the others follow by :math:`s` (then the other score).
    On the records of ``benchmarks/selection.py`` the medians of 2-4 blocks differ by less
    than 10 % between families whose held-out scores differ by up to 1.3x either way; the
    other score (the forward model the inverse inverts, or the inverse of a forward model)
    separates them better there (auto within 1.2x of the best family on 21 of 22 records, 19
    without the tie rule).

    Examples
    --------
    >>> rows = [{"name": n, "inverse_nrmse_percent": i, "forward_nrmse_percent": f}
    ...         for n, i, f in [("a", 2.0, 9.0), ("b", 2.2, 1.0), ("c", 2.3, 0.5)]]
    >>> [r["name"] for r in rank(rows, "compensation")]
    ['b', 'a', 'c']
    """
    key = PURPOSES[purpose]
    other = PURPOSES["prediction" if purpose == "compensation" else "compensation"]
    finite = [r[key] for r in table if math.isfinite(r[key])]
    limit = (1.0 + TIE) * min(finite) if finite else -math.inf
    tied = sorted((r for r in table if r[key] <= limit), key=lambda r: (r[other], r[key]))
    rest = sorted((r for r in table if not r[key] <= limit), key=lambda r: (r[key], r[other]))
    return tied + rest


def family_size(name: str, n_samples: int) -> dict[str, int]:
    """Operator counts of family ``name`` for a fit on ``n_samples`` samples.

    Each family's default, reduced so that its parameters number at most about a quarter of
    the samples: ``pi`` ``n_operators <= n/4 - 2`` (default 20), ``mpi`` ``n_plays <= n/8``
    and ``n_dead_zones <= n/16`` (16 and 8), ``gpi`` ``n_operators <= n/4 - 2`` (10), ``kp``
    and ``preisach`` ``n_levels <= sqrt(n)`` (20; the grid has ``n(n+1)/2`` hysterons, held
    together by the smoothing rows). Never fewer than 2 (1 dead zone per side). Any other
    family: its registered size parameter, at most its default and ``n/4 - 2`` (``sqrt(n)``
    for a grid of ``n_levels``).

    Examples
    --------
    >>> family_size("mpi", 60), family_size("kp", 60), family_size("pi", 5000)
    ({'n_plays': 7, 'n_dead_zones': 3}, {'n_levels': 7}, {'n_operators': 20})
    """
    quarter = n_samples // 4 - 2
    if name == "mpi":
        return {"n_plays": max(2, min(16, n_samples // 8)),
                "n_dead_zones": max(1, min(8, n_samples // 16))}
    family = families()[name]
    cap = math.isqrt(n_samples) if family.size == "n_levels" else quarter
    return {family.size: max(2, min(family.default_size, cap))}


@dataclass(frozen=True)
class FamilySelection:
    """Result of :func:`select_family`.

    Attributes
    ----------
    best : str
        The selected family (the first row of :func:`rank` whose refit passed its check).
    result : FitResult
        The winner refitted on the whole window.
    table : list[dict]
        One row per candidate, in the order of :func:`rank`: ``name``, ``forward_nrmse_percent``,
        ``inverse_nrmse_percent`` (medians over the blocks), ``refused`` (the first refusal, or
        None), ``fit_seconds`` and ``blocks`` (per block: ``start``, ``stop``, ``train``
        (the fit window), ``forward``, ``inverse``, ``refused``).
    blocks : list[tuple[int, int]]
        The informative blocks ``[start, stop)``.
    settings : dict
        ``purpose``, ``candidates``, ``n_blocks``, ``start``, ``stop``, ``warmup``,
        ``options``,
        ``uninformative`` (the blocks left out), ``sample_time``, ``stride`` (the ranking's,
        module docstring) and ``rates`` (the rate segments ``[start, stop, half_period]``
        when the window has several, else None).
    """

    best: str
    result: FitResult
    table: list[dict[str, Any]]
    blocks: list[tuple[int, int]]
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def model(self):
        """The selected model (refitted on the whole window)."""
        return self.result.model

    def records(self) -> list[dict[str, Any]]:
        """The table with every infinite score as None (JSON has no infinity)."""
        def safe(v):
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, dict):
                return {k: safe(x) for k, x in v.items()}
            if isinstance(v, list):
                return [safe(x) for x in v]
            return v
        return safe(self.table)

    def format_table(self) -> str:
        """The table as aligned text under a line that says what the scores are: the median
        scores, then the inverse (or forward, for ``purpose="prediction"``) score of each
        block."""
        key = "inverse" if self.settings.get("purpose") == "compensation" else "forward"
        width = max(10, 2 + max(len(row["name"]) for row in self.table))
        lines = ["free-run NRMSE on the held-out blocks, medians over them: forward % = the "
                 "output y predicted from u, in % of y's range over the fit window; inverse % = "
                 "the input u the exact inverse predicts from y, in % of u's range there",
                 f"{'family':<{width}}{'forward %':>11}{'inverse %':>11}  {key} % per block"
                 f" {[list(b) for b in self.blocks]}"]
        for row in self.table:
            mark = "  <- best" if row["name"] == self.best else ""
            per = " ".join(f"{b[key]:.3f}" for b in row["blocks"])
            lines.append(f"{row['name']:<{width}}{row['forward_nrmse_percent']:>11.3f}"
                         f"{row['inverse_nrmse_percent']:>11.3f}  {per}{mark}")
            if row["refused"]:
                lines.append(f"{'':<{width}}{row['refused']}")
        return "\n".join(lines)


def _nrmse(pred: np.ndarray, meas: np.ndarray, scale: float) -> float:
    return 100.0 * float(np.sqrt(np.mean((pred - meas) ** 2))) / scale


def block_scores(model, u: np.ndarray, y: np.ndarray, a: int, b: int,
                 u_range: tuple[float, float], y_range: tuple[float, float],
                 history=None) -> tuple[float, float]:
    """Forward and inverse NRMSE (percent of ``y_range`` and ``u_range``) of ``model`` over
    samples ``a <= k < b``, both run free over the whole record (see the module docstring;
    the inverse's command is clipped to ``u_range``; ``inf`` if there is no inverse), from
    rest or from the states after the fit's ``history`` (``settings["history"]``,
    :mod:`hystcomp.identification.history`)."""
    state = history_state(model, history)
    forward = _nrmse(run_from(model, u, state)[a:b], y[a:b], y_range[1] - y_range[0])
    try:
        command, _ = model.inverse().run(y, history_inverse_state(model, state, history))
    except InversionError:
        return forward, math.inf
    command = np.clip(command, *u_range)
    return forward, _nrmse(command[a:b], u[a:b], u_range[1] - u_range[0])


def _stride(segments: list[tuple[int, int, float]]) -> int:
    """The stride of the timed ranking over the rate segments of a record: the largest that
    keeps :data:`SCORING_HALF_PERIOD` samples in a half-period of its fastest loop (1: no
    segments or no loops)."""
    fastest = min((h for *_, h in segments), default=math.inf)
    return max(1, int(fastest // SCORING_HALF_PERIOD)) if math.isfinite(fastest) else 1


def _unseen_rate_window(segments: list[tuple[int, int, float]], i: int, low: int,
                        high: int) -> tuple[int, int]:
    """The longer contiguous window before or after segment ``i`` that holds no segment at
    its rate (:func:`rate_segments`), within ``[low, high)``."""
    a, b, half = segments[i]
    similar = [j for j, seg in enumerate(segments)
               if j != i and not _apart(np.array([seg[2]]), np.array([half]))]
    before = max((segments[j][1] for j in similar if j < i), default=low)
    after = min((segments[j][0] for j in similar if j > i), default=high)
    return (before, a) if a - before >= after - b else (b, after)


def select_family(u, y, *, purpose: str = "compensation",
                  candidates: Sequence[str] | None = None,
                  n_blocks: int = 4, start: int = 0, stop: int | None = None,
                  warmup: int | None = None, options: dict[str, dict] | None = None,
                  sample_time: float | None = None, input_unit: str = "",
                  output_unit: str = "") -> FamilySelection:
    """Select a family by blocked cross-validation for ``purpose``; refit the winner.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Actuator input and measured output (the whole record; operators run from sample 0).
    purpose : {"compensation", "prediction"}, default "compensation"
        Rank by the inverse score (the model will be inverted) or by the forward score.
    candidates : sequence of str, optional
        Families out of :func:`~hystcomp.identification.selection.candidate_fits`, and with
        ``sample_time`` also out of :func:`timed_families` (default: all of them).
    n_blocks : int, default 4
        Blocks of the window (at least 2, each at least :data:`MIN_BLOCK_SAMPLES` samples);
        on a window at several rates (with ``sample_time``) the rate segments instead.
    start, stop : int
        The window ``start <= k < stop`` that is refitted on.
    warmup : int, optional
        The first ``warmup`` samples of the window drive the operators from rest but are
        neither fitted nor scored: the blocks cut ``start + warmup <= k < stop``, and the
        winner is refitted with this ``warmup``. Default None: every fit estimates the
        operators' initial state from the record
        (:func:`~hystcomp.identification.history.fit_history`) and its blocks are scored
        from that state.
    options : dict, optional
        Per-family keyword arguments of its fit, e.g. ``{"kp": {"n_levels": 12}}`` (default
        :func:`family_size` of each fit's sample count).
    sample_time : float, optional
        The record's sample time (s): the timed families take part, fitted at it, and the
        blocks are hold- and rate-aware (module docstring, "Timed records"). Default None:
        the static families on the blocks where the input moves.
    input_unit, output_unit : str

    Returns
    -------
    FamilySelection

    Raises
    ------
    ValidationError
        Unknown purpose or candidate, a window too short for ``n_blocks`` blocks, no
        informative block, or every candidate refused.
    """
    owner = "select_family"
    us = as_signal(u, "u", owner)
    ys = as_signal(y, "y", owner)
    check_same_length(us, "u", ys, "y", owner)
    if purpose not in PURPOSES:
        raise ValidationError(f"purpose of {owner} must be one of {sorted(PURPOSES)}; got "
                              f"{purpose!r}")
    ts = (None if sample_time is None
          else as_float(sample_time, "sample_time", owner, low=0.0, low_open=True))
    timed = set(timed_families()) if ts is not None else set()
    names, opts = check_candidates(candidates, options, owner,
                                   known=[*candidate_fits(), *sorted(timed)])
    fits_of = {name: families()[name].fit_model for name in names}
    takes = {n: {k for k in ("warmup", "check") if families()[n].fit_takes(k)} for n in names}
    k0 = as_int(start, "start", owner, low=0, high=us.size - 1)
    k1 = us.size if stop is None else as_int(stop, "stop", owner, low=k0 + 1, high=us.size)
    w = None if warmup is None else as_int(warmup, "warmup", owner, low=0, high=k1 - k0 - 2)
    nb = as_int(n_blocks, "n_blocks", owner, low=2)
    kb = k0 + (w or 0)  # the blocks cut [kb, k1): the window after the warm-up
    if k1 - kb < nb * MIN_BLOCK_SAMPLES:
        raise ValidationError(
            f"the window of {owner} is too short: {nb} blocks of at least "
            f"{MIN_BLOCK_SAMPLES} samples need {nb * MIN_BLOCK_SAMPLES} samples; got "
            f"{k1 - kb} (start={k0}, stop={k1}" + (f", warmup={w})" if w else ")"))
    u_range = (float(us[kb:k1].min()), float(us[kb:k1].max()))
    y_range = (float(ys[kb:k1].min()), float(ys[kb:k1].max()))
    if not (u_range[1] > u_range[0] and y_range[1] > y_range[0]):
        raise ValidationError(f"u and y of {owner} must not be constant over the window "
                              f"[{kb}, {k1})")
    reversal = MIN_BLOCK_RANGE * (u_range[1] - u_range[0])
    segments = [] if ts is None else rate_segments(us, kb, k1, reversal)
    stride = _stride(segments)
    window = (us, ys, ts, k0, k1, w)   # the refit's: the whole record
    if stride > 1:   # over-sampled: the blocks are fitted and scored on every stride-th sample
        us, ys, ts = us[::stride], ys[::stride], ts * stride
        k0, k1, kb = (-(-k // stride) for k in (k0, k1, kb))
        u_range = (float(us[kb:k1].min()), float(us[kb:k1].max()))
        y_range = (float(ys[kb:k1].min()), float(ys[kb:k1].max()))
        segments = rate_segments(us, kb, k1, reversal)
    edges = np.linspace(kb, k1, nb + 1).round().astype(int)
    all_blocks = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
    moving = [np.ptp(us[a:b]) >= MIN_BLOCK_RANGE * (u_range[1] - u_range[0])
              for a, b in all_blocks]
    blocks = [blk for blk, m in zip(all_blocks, moving) if m]
    if not blocks:
        raise ValidationError(f"no block of the window of {owner} is informative: the input "
                              f"moves over less than {MIN_BLOCK_RANGE:.0%} of its range in "
                              f"each of {all_blocks}")
    trains: dict[tuple[int, int], tuple[int, int]] = {}
    if ts is not None:
        if len(segments) > 1:   # several rates: score each segment, fit on other rates
            all_blocks = [(a, b) for a, b, _ in segments]
            moving = [np.ptp(us[a:b]) >= MIN_BLOCK_RANGE * (u_range[1] - u_range[0])
                      for a, b in all_blocks]
            blocks = [blk for blk, m in zip(all_blocks, moving) if m]
            trains = {blk: _unseen_rate_window(segments, i, kb, k1)
                      for i, blk in enumerate(all_blocks) if moving[i]}
        else:                   # holds: each block with the still blocks after it
            ends = [a for a, _ in blocks[1:]] + [k1]
            blocks = [(a, end) for (a, _), end in zip(blocks, ends)]

    def fit(name: str, a: int, b: int, check: bool, warm: int | None,
            record: tuple = (us, ys, ts)) -> FitResult:
        us, ys, ts = record
        kw = opts.get(name) or family_size(name, b - a - (warm or 0))
        extra = {}
        if name in timed:
            extra["sample_time"] = ts
        if "warmup" in takes[name]:
            if warm is not None or name not in timed:   # a timed fit keeps its own default
                extra["warmup"] = warm
        else:  # a fit of another package runs from rest: its warm-up is a later start
            a += warm or 0
        if "check" in takes[name]:
            return fits_of[name](us, ys, start=a, stop=b, check=check, input_unit=input_unit,
                                 output_unit=output_unit, **extra, **kw)
        # a fit function of another package knows no ``check``: the same check applied here
        res = fits_of[name](us, ys, start=a, stop=b, input_unit=input_unit,
                            output_unit=output_unit, **extra, **kw)
        if check:
            check_fit(res.model, us, ys, name, start=a, stop=b,
                      history=res.settings.get("history"))
        return res

    table = []
    for name in names:
        t0 = time.perf_counter()
        rows, refused = [], None
        reason = families()[name].not_a_compensator if purpose == "compensation" else ""
        for a, b in blocks:
            train = trains.get((a, b)) or ((kb, a) if a - kb >= k1 - b else (b, k1))
            row = {"start": a, "stop": b, "train": list(train), "forward": math.inf,
                   "inverse": math.inf, "refused": None}
            try:
                # a given warm-up is the samples before the block fit's window (from rest)
                res = fit(name, *train, check=False, warm=None if w is None else 0)
                row["forward"], row["inverse"] = block_scores(
                    res.model, us, ys, a, b, u_range, y_range, res.settings.get("history"))
            except (FitRejectedError, ValidationError) as exc:
                row["refused"] = str(exc)
                refused = refused or f"block [{a}, {b}): {exc}"
            if reason:  # scored forward for the table, never ranked as a compensator
                row["inverse"] = math.inf
            rows.append(row)
        if reason:
            refused = f"not a compensator: {reason}"
        table.append({"name": name,
                      "forward_nrmse_percent": float(np.median([r["forward"] for r in rows])),
                      "inverse_nrmse_percent": float(np.median([r["inverse"] for r in rows])),
                      "refused": refused, "fit_seconds": time.perf_counter() - t0,
                      "blocks": rows})
    key = PURPOSES[purpose]
    table = rank(table, purpose)
    uninformative = [blk for blk in all_blocks   # scored in no block
                     if not any(a <= blk[0] and blk[1] <= b for a, b in blocks)]
    us, ys, ts, k0, k1, w = window

    def at(k: int) -> int:   # a sample of the strided record in the whole record
        return min(k * stride, k1)

    for row in table:
        for blk in row["blocks"]:
            blk.update(start=at(blk["start"]), stop=at(blk["stop"]),
                       train=[at(k) for k in blk["train"]])
    blocks = [(at(a), at(b)) for a, b in blocks]
    settings = {"purpose": purpose, "candidates": names, "n_blocks": nb, "start": k0,
                "stop": k1, "warmup": w, "options": opts, "sample_time": ts, "stride": stride,
                "rates": ([[at(a), at(b), h * stride] for a, b, h in segments]
                          if len(segments) > 1 else None),
                "uninformative": [[at(a), at(b)] for a, b in uninformative]}
    failures = []
    for row in table:
        if not math.isfinite(row[key]):
            break
        try:
            result = fit(row["name"], k0, k1, check=True, warm=w, record=(us, ys, ts))
        except (FitRejectedError, ValidationError) as exc:
            row["refused"] = f"refit on the window: {exc}"
            failures.append(str(exc))
            continue
        return FamilySelection(row["name"], result, table, blocks, settings)
    raise FitRejectedError(f"{owner}: every candidate was refused; " + (
        failures[0] if failures else next((r["refused"] for r in table if r["refused"]),
                                          "no finite score")))
