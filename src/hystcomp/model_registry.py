"""The model family registry: one descriptor per model family, from which every list of
families derives.

A :class:`Family` says what the commands and the library need to know of a family: its short
name (``hystcomp identify --family NAME``, a candidate of
:func:`~hystcomp.identification.select_model`), its role (a forward model ``u -> y`` or an
inverse ``y -> u``), how its model is inverted (``"analytic"``, ``"bisection"`` or
``"none"``), its fit function, the keyword that sets its size with the default and quick
values, the options of its fit that ``identify`` offers (:class:`FitOption`), the C emitter
of its compensator if it has one, and capability tags (:data:`TAGS`).
``identify``, ``--family auto``, ``simulate``, ``tune``, ``export``, the bisection inverse and
``reproduce`` read this registry; none of them lists families of its own.

A descriptor names its code by reference, ``"module:attribute"`` as an entry point does, so
this module imports no model, fit function or emitter (the command line starts without them)
and sits below every layer that provides them; :meth:`Family.load` imports one on use.

Families of other packages
--------------------------
An installed distribution adds families with entry points in the group :data:`GROUP`, each
naming a :class:`Family` (or a sequence of them)::

    [project.entry-points."hystcomp.models"]
    geo = "my_package.family:FAMILY"

They are found on the first call of :func:`families` and then reach every command like a
built-in family. :func:`register_family` adds one in-process (a script, a notebook).
"""

from __future__ import annotations

import functools
import inspect
import importlib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from types import MappingProxyType
from typing import Any

from .errors import ValidationError

__all__ = ["GROUP", "ROLES", "INVERSES", "TAGS", "OPTION_KINDS", "FitOption", "Family",
           "families", "family", "register_family", "load", "family_of"]

#: Entry-point group of families provided by other distributions.
GROUP = "hystcomp.models"
#: ``"forward"``: the model maps the actuator input to its output; ``"inverse"``: the model
#: maps the desired output to the input (a compensator as it is).
ROLES = ("forward", "inverse")
#: How the family's model is inverted: exactly by :meth:`inverse` (``"analytic"``), by
#: :class:`~hystcomp.models.BisectionInverse` (``"bisection"``), or not at all (``"none"``).
INVERSES = ("analytic", "bisection", "none")
#: The capability tags and what each means.
TAGS: Mapping[str, str] = MappingProxyType({
    "candidate": "a candidate of select_model and of hystcomp identify --family auto",
    "least_squares": "a linear least-squares fit: identify's --method, --solver, "
                     "--forgetting-factor and --monotone apply",
    "weighted": "a weighted fit: identify's --band applies",
    "bisection": "BisectionInverse accepts its model (a monotone one-step map), also when "
                 "its inverse kind is analytic for some parameters",
    "fixed_ends": "its outputs at the ends of the input range do not depend on the state "
                  "(every hysteron down / up), the reachable range of a compensator",
    "timed": "its model has dynamics at a sample time: identify passes the record's "
             "sample_time to its fit, and ranks it with --family auto --timed",
})

#: The kinds of value of a :class:`FitOption`: an integer, a real number, a switch
#: (``--x/--no-x``) and a range (two real numbers, low < high).
OPTION_KINDS = ("int", "float", "flag", "range")

_NAME = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")
_REF = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*")


def load(ref: str) -> Any:
    """The object a ``"module:attribute"`` reference names (imported on first use)."""
    module, _, attr = ref.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class FitOption:
    """An option of a family's fit that ``hystcomp identify`` offers as ``--KEYWORD`` (the
    keyword's ``_`` spelled ``-``), given to the fit as ``keyword=value`` when the command
    line sets it (else the fit's default applies).

    Parameters
    ----------
    keyword : str
        The fit function's keyword.
    kind : {"int", "float", "flag", "range"}
        Its value (:data:`OPTION_KINDS`).
    help : str
        One clause for ``identify --help``.
    default : optional
        The fit's default, shown in the help.
    low, high : float, optional
        Bounds of the value (of both ends of a range); none for a flag.
    low_open : bool, default False
        ``low`` itself is excluded.
    choices : sequence of int or float, optional
        The only values allowed (an int or float option without bounds), e.g. the odd
        degrees ``(1, 3, 5, 7)``.

    Two families that offer one keyword offer it with one kind (one option of ``identify``);
    its bounds, choices and default are each family's, and ``identify`` checks a value
    against the chosen family's.
    """

    keyword: str
    kind: str
    help: str
    default: Any = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.keyword, str) or not self.keyword.isidentifier() \
                or self.keyword != self.keyword.lower():
            raise ValidationError(f"keyword of FitOption must be a lower-case Python "
                                  f"identifier; got {self.keyword!r}")
        owner = f"FitOption {self.keyword!r}"
        if self.kind not in OPTION_KINDS:
            raise ValidationError(f"kind of {owner} must be one of {OPTION_KINDS}; got "
                                  f"{self.kind!r}")
        if not isinstance(self.help, str) or not self.help.strip():
            raise ValidationError(f"help of {owner} must be a non-empty str; got "
                                  f"{self.help!r}")
        for key in ("low", "high"):
            value = getattr(self, key)
            if value is not None and (self.kind == "flag" or not _real(value)):
                allowed = "None" if self.kind == "flag" else "None or a real number"
                raise ValidationError(f"{key} of {owner} must be {allowed} (kind "
                                      f"{self.kind!r}); got {value!r}")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValidationError(f"low of {owner} must be < high; got low = {self.low!r}, "
                                  f"high = {self.high!r}")
        if not isinstance(self.low_open, bool):
            raise ValidationError(f"low_open of {owner} must be a bool; got "
                                  f"{self.low_open!r}")
        if self.choices is not None:
            self._check_choices(owner)

    def _check_choices(self, owner: str) -> None:
        """``choices``: distinct values of an int or float option without bounds, the
        default among them."""
        if self.kind not in ("int", "float") or self.low is not None or self.high is not None:
            raise ValidationError(f"choices of {owner} must be None for a {self.kind!r} "
                                  f"option or one with bounds; got {self.choices!r}")
        choices = tuple(self.choices) if isinstance(self.choices, (tuple, list)) else ()
        fits = (lambda v: isinstance(v, int) and not isinstance(v, bool)) \
            if self.kind == "int" else _real
        if not choices or not all(fits(v) for v in choices) \
                or len(set(choices)) != len(choices):
            raise ValidationError(f"choices of {owner} must be distinct {self.kind} values; "
                                  f"got {self.choices!r}")
        if self.default is not None and self.default not in choices:
            raise ValidationError(f"default of {owner} must be one of its choices "
                                  f"{choices}; got {self.default!r}")
        object.__setattr__(self, "choices", choices)

    @property
    def flag(self) -> str:
        """The command-line spelling, ``--`` and the keyword with ``-`` for ``_``."""
        return "--" + self.keyword.replace("_", "-")

    @property
    def allowed(self) -> str:
        """The values it takes, as ``identify --help`` says them (``1<=x<=8``, ``x>0``,
        ``1, 3, 5 or 7``); empty when any value of its kind is."""
        if self.choices is not None:
            *head, last = (f"{v:g}" for v in self.choices)
            return f"{', '.join(head)} or {last}" if head else last
        low = "" if self.low is None else f"{self.low:g}{'<' if self.low_open else '<='}"
        high = "" if self.high is None else f"<={self.high:g}"
        if low and not high:
            return f"x{'>' if self.low_open else '>='}{self.low:g}"
        return f"{low}x{high}" if low or high else ""

    def admits(self, value) -> bool:
        """Whether a number (or one end of a range) is among :attr:`allowed`."""
        if self.choices is not None:
            return value in self.choices
        return not ((self.low is not None
                     and (value < self.low or (self.low_open and value == self.low)))
                    or (self.high is not None and value > self.high))


@dataclass(frozen=True)
class Family:
    """One model family (see the module docstring).

    Parameters
    ----------
    name : str
        Short name: lower-case words joined by ``-`` (``identify --family NAME``).
    role : {"forward", "inverse"}
    model : str
        ``"module:Class"`` of the fitted model (registered for model files with
        :func:`~hystcomp.model_io.register_model`).
    fit : str
        ``"module:function"`` of ``fit(u, y, *, start, stop, input_unit, output_unit,
        **options) -> FitResult`` (the input and output of the measured record, also for an
        inverse family).
    inverse : {"analytic", "bisection", "none"}
        How the model is inverted (:data:`INVERSES`).
    size : str
        Keyword of ``fit`` that sets the model size (``identify --n-operators``).
    default_size, quick_size : int
        Its value in ``identify`` and :func:`~hystcomp.identification.select_model` (the
        fit function's default, for a built-in family) and in ``identify`` with
        ``HYSTCOMP_QUICK=1``.
    size_label : str, default "operators"
        What the size counts, in the command's messages.
    inverse_model : str, optional
        ``"module:Class"`` of ``model.inverse()`` (a forward family with an inverse).
    c_emitter : str, optional
        ``"module:function"`` of the C emitter of the compensator
        (:func:`~hystcomp.export.register_c_family`): of ``inverse_model`` for a forward
        family, of ``model`` for an inverse family.
    options : mapping, optional
        Fit options the family is fitted with unless the caller gives them.
    tags : iterable of str, optional
        Capabilities out of :data:`TAGS`.
    help : str, optional
        One line for ``identify --help``.
    not_a_compensator : str, optional
        Why the family's model does not serve as an inverse compensator and what to fit
        instead (one clause); empty when it does. ``simulate`` and ``tune`` refuse such a
        model file with this reason, ``select_family(purpose="compensation")`` (``identify
        --family auto --for compensation``) does not rank the family.
    fit_options : sequence of FitOption, optional
        The options of its fit that ``identify`` offers (``--degree``, ``--na``, ...); one
        given for another family is refused.
    """

    name: str
    role: str
    model: str
    fit: str
    inverse: str
    size: str
    default_size: int
    quick_size: int
    size_label: str = "operators"
    inverse_model: str | None = None
    c_emitter: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    tags: frozenset[str] = frozenset()
    help: str = ""
    not_a_compensator: str = ""
    fit_options: tuple[FitOption, ...] = ()

    def __post_init__(self) -> None:
        owner = "Family"
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ValidationError(f"name of {owner} must be lower-case words joined by '-'; "
                                  f"got {self.name!r}")
        owner = f"Family {self.name!r}"
        for key, allowed in (("role", ROLES), ("inverse", INVERSES)):
            if getattr(self, key) not in allowed:
                raise ValidationError(f"{key} of {owner} must be one of {allowed}; got "
                                      f"{getattr(self, key)!r}")
        for key in ("model", "fit", "inverse_model", "c_emitter"):
            ref = getattr(self, key)
            if (ref is not None or key in ("model", "fit")) and not (
                    isinstance(ref, str) and _REF.fullmatch(ref)):
                raise ValidationError(f"{key} of {owner} must be a reference 'module:name'; "
                                      f"got {ref!r}")
        for key in ("default_size", "quick_size"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValidationError(f"{key} of {owner} must be an int >= 1; got {value!r}")
        if not isinstance(self.size, str) or not self.size.isidentifier():
            raise ValidationError(f"size of {owner} must be the fit's keyword; got "
                                  f"{self.size!r}")
        tags = frozenset(self.tags)
        unknown = sorted(tags - set(TAGS))
        if unknown:
            raise ValidationError(f"tags of {owner} must be among {sorted(TAGS)}; got "
                                  f"{unknown[0]!r}")
        object.__setattr__(self, "tags", tags)
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))
        if not isinstance(self.not_a_compensator, str):
            raise ValidationError(f"not_a_compensator of {owner} must be a str; got "
                                  f"{self.not_a_compensator!r}")
        opts = tuple(self.fit_options)
        for opt in opts:
            if not isinstance(opt, FitOption):
                raise ValidationError(f"fit_options of {owner} must be FitOption "
                                      f"descriptors; got {opt!r}")
        keywords = [opt.keyword for opt in opts]
        twice = sorted({k for k in keywords if keywords.count(k) > 1} | (
            {self.size} & set(keywords)))
        if twice:
            raise ValidationError(f"fit_options of {owner} must name each keyword once and "
                                  f"not the size {self.size!r}; got {twice[0]!r}")
        object.__setattr__(self, "fit_options", opts)

    def load(self, key: str) -> Any:
        """The object of the reference ``key`` (``"model"``, ``"fit"``, ``"inverse_model"``,
        ``"c_emitter"``), or None when the family has none."""
        ref = getattr(self, key)
        return None if ref is None else load(ref)

    def fit_takes(self, keyword: str) -> bool:
        """Whether the fit function takes ``keyword`` (by name or through ``**options``)."""
        params = inspect.signature(self.load("fit")).parameters
        return keyword in params or any(p.kind is p.VAR_KEYWORD for p in params.values())

    def fit_model(self, u, y, **options):
        """``fit(u, y, **options)`` with the family's defaults below them: its size
        ``default_size`` and its :attr:`options`."""
        return self.load("fit")(u, y, **{self.size: self.default_size, **self.options,
                                         **options})

    @property
    def compensator_model(self) -> str | None:
        """The reference of the class the C emitter writes: the inverse model of a forward
        family, the model of an inverse family."""
        return self.model if self.role == "inverse" else self.inverse_model


_IDENTIFICATION = "hystcomp.identification"
#: The poles of the linear dynamics G of the Hammerstein families, and their numerator
#: coefficients (the default differs by family).
_NA = FitOption("na", "int", "poles of the linear dynamics G", 2, low=0)


def _nb(default: int) -> FitOption:
    """The option ``--nb`` with the family's default."""
    return FitOption("nb", "int", "numerator coefficients b_0..b_{nb-1} of G", default, low=1)
#: The built-in families, in the order of ``identify --help`` and of ``select_model``.
BUILTIN = (
    Family("pi", "forward", "hystcomp.models.pi:PIModel", f"{_IDENTIFICATION}.fit:fit_pi",
           "analytic", "n_operators", 20, 20, inverse_model="hystcomp.models.pi:PIModel",
           c_emitter="hystcomp.export.c_families:emit_pi",
           tags={"candidate", "least_squares"},
           help="forward PI model, play form (u -> y), compensated by its exact inverse"),
    Family("mpi", "forward", "hystcomp.models.modified_pi:ModifiedPIModel",
           f"{_IDENTIFICATION}.families:fit_modified_pi", "analytic", "n_plays", 16, 8,
           size_label="plays", inverse_model="hystcomp.models.modified_pi:ModifiedPIInverse",
           c_emitter="hystcomp.export.c_families:emit_modified_pi_inverse", tags={"candidate"},
           help="modified PI (plays and dead zones: asymmetric, saturated loops), exact "
                "inverse"),
    Family("gpi", "forward", "hystcomp.models.generalized_pi:GeneralizedPIModel",
           f"{_IDENTIFICATION}.families:fit_generalized_pi", "analytic", "n_operators", 10, 6,
           inverse_model="hystcomp.models.generalized_pi:GeneralizedPIInverse",
           c_emitter="hystcomp.export.c_families:emit_generalized_pi_inverse",
           tags={"candidate", "bisection"},
           help="generalized PI (plays of a tanh envelope), exact inverse"),
    Family("kp", "forward", "hystcomp.models.preisach:KPModel",
           f"{_IDENTIFICATION}.families:fit_kp", "bisection", "n_levels", 20, 10,
           size_label="levels", inverse_model="hystcomp.models.bisection:BisectionInverse",
           tags={"candidate", "bisection", "fixed_ends"},
           help="KP model (ramp hysterons on a grid of n levels), inverse by bisection"),
    Family("preisach", "forward", "hystcomp.models.preisach:PreisachModel",
           f"{_IDENTIFICATION}.families:fit_preisach", "bisection", "n_levels", 20, 10,
           size_label="levels", inverse_model="hystcomp.models.bisection:BisectionInverse",
           tags={"candidate", "bisection", "fixed_ends"},
           help="discrete Preisach model (relays on a grid of n levels), inverse by "
                "bisection",
           not_a_compensator="its exact inverse is a staircase (a relay switches its whole "
                             "weight at once, so the command jumps and chatters); fit --family "
                             "kp, whose ramp hysterons have a continuous inverse"),
    Family("pi-creep", "forward", "hystcomp.models.creep:PICreepModel",
           f"{_IDENTIFICATION}.creep:fit_pi_creep", "analytic", "n_operators", 20, 10,
           inverse_model="hystcomp.models.creep:PICreepInverse", tags={"timed"},
           help="PI model with creep lags on its output (records with holds; runs at the "
                "record's sample time), exact compensator",
           fit_options=(FitOption("n_creep", "int", "creep lags, their rates log-spaced over "
                                  "--creep-range clipped to what the record resolves", 6,
                                  low=1),
                        FitOption("creep_range", "range", "lowest and highest creep rate, 1/s",
                                  (1e-3, 1e2), low=0.0, low_open=True))),
    Family("rate-pi", "forward", "hystcomp.models.rate_pi:RatePIModel",
           f"{_IDENTIFICATION}.rate_pi:fit_rate_pi", "analytic", "n_operators", 20, 10,
           inverse_model="hystcomp.models.rate_pi:RatePIInverse", tags={"timed"},
           help="rate-dependent PI (thresholds widen with the input rate; records at several "
                "rates, runs at the record's sample time), exact compensator"),
    Family("rate-pi-lp", "forward", "hystcomp.models.rate_pi:RatePIModel",
           f"{_IDENTIFICATION}.rate_pi:fit_rate_pi", "analytic", "n_operators", 20, 10,
           inverse_model="hystcomp.models.rate_pi:RatePIInverse", tags={"timed"},
           options={"rate_time_constant": None, "min_slope": 0.05},
           help="rate-dependent PI whose thresholds follow a low-passed input rate (its time "
                "constant fitted; records at several rates), exact compensator"),
    Family("hammerstein", "forward", "hystcomp.models.hammerstein:HammersteinModel",
           f"{_IDENTIFICATION}.hammerstein:fit_hammerstein", "analytic", "n_operators", 20, 10,
           inverse_model="hystcomp.models.hammerstein:HammersteinInverse", tags={"timed"},
           help="Hammerstein model (PI hysteresis, then linear dynamics of orders --na, --nb, "
                "fitted by simulation error; runs at the record's sample time), exact "
                "compensator",
           fit_options=(_NA, _nb(2))),
    Family("hammerstein-static", "forward",
           "hystcomp.models.hammerstein:StaticHammersteinModel",
           f"{_IDENTIFICATION}.hammerstein:fit_static_hammerstein", "analytic", "static_size",
           20, 10, size_label="levels",
           inverse_model="hystcomp.models.hammerstein:StaticHammersteinInverse", tags={"timed"},
           help="Hammerstein model over a static KP model (its levels the size), then linear "
                "dynamics of orders --na, --nb fitted by simulation error on the KP model's "
                "output (runs at the record's sample time), exact compensator",
           fit_options=(_NA, _nb(1))),
    Family("hammerstein-lag", "forward",
           "hystcomp.models.hammerstein:StaticHammersteinModel",
           f"{_IDENTIFICATION}.hammerstein:fit_static_hammerstein", "analytic", "static_size",
           20, 10, size_label="levels",
           inverse_model="hystcomp.models.hammerstein:StaticHammersteinInverse", tags={"timed"},
           options={"input_time_constant": None},
           help="Hammerstein model over a static KP model behind a first-order input lag (its "
                "time constant fitted; records at several rates), then linear dynamics of "
                "orders --na, --nb, exact compensator (a lead after the KP inverse)",
           fit_options=(_NA, _nb(1))),
    Family("hysteretic-oscillator", "forward",
           "hystcomp.models.oscillator:HystereticOscillatorModel",
           f"{_IDENTIFICATION}.oscillator:fit_hysteretic_oscillator", "none", "n_operators", 10,
           4, tags={"timed"},
           help="hysteretic oscillator (a mass-spring-damper with a PI restoring force of the "
                "displacement, fitted by simulation error; runs at the record's sample time), "
                "no compensator",
           fit_options=(FitOption("degree", "int", "odd degree of the output map g of the "
                                  "restoring force (1: the PI force)", 1,
                                  choices=(1, 3, 5, 7)),),
           not_a_compensator="it is inverted through its dynamics by "
                             "HystereticOscillatorModel.feedforward on a smooth reference, "
                             "not by a compensator of the compiled contract"),
    Family("duhem-oscillator", "forward", "hystcomp.models.oscillator:DuhemOscillatorModel",
           f"{_IDENTIFICATION}.oscillator:fit_duhem_oscillator", "none", "n_knots", 16, 6,
           size_label="knots", tags={"timed"},
           help="Duhem oscillator (a mass-spring-damper whose hysteretic force z obeys dz/dt "
                "= f(z, sign y') y', the slope functions on --n-operators knots, fitted "
                "by simulation error; runs at the record's sample time), no compensator",
           not_a_compensator="it is inverted through its dynamics by "
                             "DuhemOscillatorModel.feedforward on a smooth reference, not by "
                             "a compensator of the compiled contract"),
    Family("pi-poly", "forward", "hystcomp.models.pi_poly:PIPolyModel",
           f"{_IDENTIFICATION}.pi_poly:fit_pi_poly", "analytic", "n_operators", 20, 10,
           inverse_model="hystcomp.models.pi_poly:PIPolyInverse",
           help="PI model then a fitted polynomial output map (butterfly strain loops), "
                "compensated on the map's monotone branch at the top of the drive",
           fit_options=(FitOption("degree", "int", "degree d of the output map", 2, low=1,
                                  high=8),
                        FitOption("even", "flag", "only the map's even powers a_2, a_4, ... "
                                  "(a symmetric butterfly; needs --degree >= 2)", False))),
    Family("inverse-pi", "inverse", "hystcomp.models.stop_pi:StopPIModel",
           "hystcomp.experiments:fit_banded_inverse", "analytic", "n_operators", 2000, 200,
           inverse_model="hystcomp.models.stop_pi:StopPIModel",
           c_emitter="hystcomp.export.c_families:emit_stop_pi",
           tags={"least_squares", "weighted"},
           help="the paper's direct inverse, stop form (y -> u), weighted like "
                "hystcomp.experiments.identify_inverse"),
)

_REGISTERED: dict[str, Family] = {}


def _add(table: dict[str, Family], fam: Any, source: str) -> None:
    if not isinstance(fam, Family):
        raise TypeError(f"{source} must give a hystcomp.model_registry.Family; got "
                        f"{type(fam).__name__}")
    other = table.get(fam.name)
    if other is not None and other != fam:
        raise ValidationError(f"family name {fam.name!r} of {source} is already taken (model "
                              f"{other.model})")
    for opt in fam.fit_options:
        for known in table.values():
            theirs = next((o for o in known.fit_options if o.keyword == opt.keyword), None)
            if theirs is not None and known.name != fam.name and theirs.kind != opt.kind:
                raise ValidationError(
                    f"fit option {opt.flag} of family {fam.name!r} ({source}) must be of the "
                    f"kind it is for {known.name!r} (one option of identify), "
                    f"{theirs.kind!r}; got {opt.kind!r}")
    table[fam.name] = fam


@functools.cache
def _discovered() -> tuple[Family, ...]:
    """The families of the entry points of :data:`GROUP` (loaded once per process)."""
    found: dict[str, Family] = {fam.name: fam for fam in BUILTIN}
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name):
        obj = ep.load()
        for fam in (obj if isinstance(obj, (list, tuple)) else (obj,)):
            _add(found, fam, f"entry point {ep.name!r} of group {GROUP}")
    return tuple(found.values())[len(BUILTIN):]


def register_family(fam: Family) -> Family:
    """Add ``fam`` to this process's registry; returns it.

    Raises
    ------
    ValidationError
        Its name is taken by another family (registering the same descriptor again is
        allowed).
    """
    table = families()
    _add(table, fam, "register_family")
    _REGISTERED[fam.name] = fam
    return fam


def families() -> dict[str, Family]:
    """``{name: Family}``: the built-in families, then those of installed distributions'
    entry points, then those of :func:`register_family`."""
    table = {fam.name: fam for fam in BUILTIN + _discovered()}
    table.update(_REGISTERED)
    return table


def family(name: str) -> Family:
    """The family called ``name``.

    Raises
    ------
    ValidationError
        No family has that name (the message lists the names).
    """
    table = families()
    if name not in table:
        raise ValidationError(f"model family must be one of {sorted(table)}; got {name!r}")
    return table[name]


def family_of(model: Any) -> Family | None:
    """The family whose ``model`` class is the type of ``model`` (None: no family's)."""
    return next((f for f in families().values() if type(model) is load(f.model)), None)
