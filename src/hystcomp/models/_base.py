"""Shared parameter handling of the operator-superposition models and the kernel models."""

from __future__ import annotations

import inspect
import math
from typing import Any

import numpy as np

from .._kernels.plants import simulate_kernel
from .._validation import (as_float, as_signal, as_state_vector, as_thresholds, as_vector,
                           check_same_length)
from ..contract import Kernel
from ..errors import DataFileError
from ..model_io import RESERVED_KEYS, number_field, number_list, str_field
from ..operators import StreamingEvaluator
from .stream import ModelStream


def linear_weight_property(doc: str) -> property:
    """The linear weight under its public name (``PIModel.p0``, ``StopPIModel.linear_weight``)."""
    return property(lambda self: self._linear, doc=doc)


class KernelStreaming:
    """``stream()`` of every model with a kernel: a :class:`ModelStream` over it."""

    def stream(self, state=None) -> ModelStream:
        """A :class:`~hystcomp.models.ModelStream` of this model from ``state`` (this model's
        state format, its rest state by default): ``step(x) -> y`` with the state kept
        inside, checked, and ``step_unchecked(x)``, the real-time fast path; both run
        :meth:`kernel` and equal ``model(x)`` bitwise."""
        return ModelStream(self, state)


class OperatorSuperposition(KernelStreaming, StreamingEvaluator):
    """Common part of ``linear*x + sum_i w_i O_{r_i}[x] + offset`` models (O = play or stop).

    Subclasses set ``_family = (operator bank class, model kernel)``.
    """

    _linear_name = "linear_weight"

    def __init__(self, linear: float, thresholds, weights, offset: float,
                 input_unit: str, output_unit: str) -> None:
        name = type(self).__name__
        self.thresholds = as_thresholds(thresholds, "thresholds", name)
        self.weights = as_vector(weights, "weights", name)
        check_same_length(self.thresholds, "thresholds", self.weights, "weights", name)
        self._linear = as_float(linear, self._linear_name, name)
        self.offset = as_float(offset, "offset", name)
        for label, unit in (("input_unit", input_unit), ("output_unit", output_unit)):
            if not isinstance(unit, str):
                raise TypeError(f"{label} of {name} must be a str; got {type(unit).__name__}")
        self.input_unit = input_unit
        self.output_unit = output_unit
        self.thresholds.setflags(write=False)
        self.weights.setflags(write=False)

    @property
    def n_operators(self) -> int:
        """Number of operators ``n``."""
        return int(self.thresholds.size)

    def kernel(self, state=None) -> Kernel:
        """The model kernel ``step(x, params, state) -> y`` (:mod:`hystcomp.contract`).

        ``params = (thresholds, weights, linear, offset)``; the initial state is ``state``
        (this model's state format, zero by default) flattened with the kernel's work slots.
        Stepping the kernel is the unchecked fast path of :meth:`step`, bitwise equal to it.
        """
        s = self._checked_state(state, True)
        return Kernel(self._family[1], (self.thresholds, self.weights, self._linear,
                                        self.offset), self._flat_state(s))

    # -- identification (the model side of hystcomp.identification.fit_model) ------------
    @classmethod
    def structure(cls, thresholds, *, input_unit: str = "", output_unit: str = ""):
        """A model with these thresholds and zero weights: the structure a fit fills in."""
        r = as_thresholds(thresholds, "thresholds", cls.__name__)
        return cls(0.0, r, np.zeros(r.size), 0.0, input_unit=input_unit,
                   output_unit=output_unit)

    def regressors(self, x, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Rows ``start <= k < stop`` of the regressor matrix, shape ``(stop - start, n + 2)``.

        .. math:: \\varphi(k) = [x(k),\\ O_{r_1}[x](k), \\dots, O_{r_n}[x](k),\\ 1]

        with the operators (play or stop, of this model's thresholds) run over the whole ``x``
        from their zero state, so the parameters ``theta = [linear, w_1..w_n, offset]`` give
        ``y = Phi theta`` exactly as :meth:`from_params` run from its zero state.
        """
        xs = as_signal(x, "x", type(self).__name__)
        stop = xs.size if stop is None else stop
        ops, _ = self._family[0](self.thresholds).run(xs)
        Phi = np.empty((stop - start, self.n_operators + 2))
        Phi[:, 0] = xs[start:stop]
        Phi[:, 1:-1] = ops[start:stop]
        Phi[:, -1] = 1.0
        return Phi

    def from_params(self, theta):
        """The model with this structure (thresholds, units) and ``theta`` as in
        :meth:`regressors`: ``[linear, w_1..w_n, offset]``."""
        t = as_vector(theta, "theta", type(self).__name__, length=self.n_operators + 2)
        return type(self)(float(t[0]), self.thresholds, t[1:-1], float(t[-1]),
                          input_unit=self.input_unit, output_unit=self.output_unit)

    def to_dict(self) -> dict:
        """The model-file fields (:mod:`hystcomp.model_io`): ``linear_weight``,
        ``thresholds``, ``weights``, ``offset``, ``input_unit``, ``output_unit``."""
        return {"linear_weight": self._linear, "thresholds": self.thresholds.tolist(),
                "weights": self.weights.tolist(), "offset": self.offset,
                "input_unit": self.input_unit, "output_unit": self.output_unit}

    @classmethod
    def from_dict(cls, doc: dict):
        """The model of :meth:`to_dict`'s fields (extra keys are ignored)."""
        return cls(number_field(doc, "linear_weight"), number_list(doc, "thresholds"),
                   number_list(doc, "weights"), number_field(doc, "offset"),
                   input_unit=str_field(doc, "input_unit"),
                   output_unit=str_field(doc, "output_unit"))

    def __call__(self, x, state=None) -> np.ndarray:
        """Output only: ``model(x) == model.run(x)[0]``."""
        return self.run(x, state)[0]

    def _sample(self, out: np.ndarray) -> float:
        return float(out[0])

    def _same_params(self, other) -> bool:
        return (type(self) is type(other) and self._linear == other._linear
                and self.offset == other.offset
                and np.array_equal(self.thresholds, other.thresholds)
                and np.array_equal(self.weights, other.weights)
                and self.input_unit == other.input_unit
                and self.output_unit == other.output_unit)

    def __eq__(self, other) -> bool:
        return self._same_params(other)

    __hash__ = None  # mutable-free but array-valued: not hashable

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self._linear_name}={self._linear:.6g}, "
                f"n_operators={self.n_operators}, offset={self.offset:.6g})")


def lag_pole(time_constant: float, sample_time: float) -> float:
    """The pole :math:`a = e^{-T_s/\\tau}` of a sampled first-order lag
    :math:`x(k) = a\\,x(k-1) + (1 - a)\\,u(k)`, 0 for :math:`\\tau = 0` (no lag).

    Examples
    --------
    >>> lag_pole(0.0, 1e-3), round(lag_pole(1e-3, 1e-3), 6)
    (0.0, 0.367879)
    """
    return math.exp(-sample_time / time_constant) if time_constant > 0 else 0.0


def check_unit(value, name: str, owner: str) -> str:
    """A unit label: must be a str."""
    if not isinstance(value, str):
        raise TypeError(f"{name} of {owner} must be a str; got {type(value).__name__}")
    return value


def frozen(arr: np.ndarray) -> np.ndarray:
    """``arr`` made read-only (parameters are immutable once a model is built)."""
    arr.setflags(write=False)
    return arr


class KernelModel(KernelStreaming, StreamingEvaluator):
    """A model evaluated by one compiled step kernel (:class:`hystcomp.contract.Kernel`).

    Subclasses build ``self._kernel`` (a :class:`~hystcomp.contract.Kernel`) at the end of
    ``__init__`` and implement ``_fields()`` (the JSON-safe constructor arguments). ``run`` and
    ``step`` drive the kernel through :func:`hystcomp._kernels.plants.simulate_kernel`, so a
    chunked or streamed run equals one batch run bitwise. The state is a flat float64 array.
    """

    _kernel: Kernel
    input_unit: str = ""
    output_unit: str = ""

    def kernel(self, state=None) -> Kernel:
        """The compiled contract: ``step(x, params, state) -> y``, params, initial state.

        ``state`` (this model's own state format, validated; its rest state by default) is the
        kernel's initial state, e.g. ``inverse.kernel(model.inverse_state(s))``.
        """
        k = self._kernel
        return Kernel(k.step, k.params, self._checked_state(state, True))

    def initial_state(self) -> np.ndarray:
        """The state at rest (a fresh copy)."""
        return self._kernel.initial_state.copy()

    @property
    def n_state(self) -> int:
        """Length of the flat state."""
        return int(self._kernel.initial_state.size)

    def _checked_state(self, state, check_finite: bool) -> np.ndarray:
        if state is None:
            return self.initial_state()
        return as_state_vector(state, self.n_state, "state", type(self).__name__,
                               check_finite=check_finite)

    @staticmethod
    def _unflat_state(flat: np.ndarray) -> np.ndarray:
        """This model's state (a copy) of a kernel state: the flat state itself."""
        return flat.copy()

    def _run(self, xs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = np.empty(xs.size)
        simulate_kernel(self._kernel.step, self._kernel.params, state, xs, y)
        return y, state

    def _sample(self, out: np.ndarray) -> float:
        return float(out[0])

    def __call__(self, x, state=None) -> np.ndarray:
        """Output only: ``model(x) == model.run(x)[0]``."""
        return self.run(x, state)[0]

    def _fields(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """The model-file fields (:mod:`hystcomp.model_io`): the constructor arguments,
        JSON-ready, and the units."""
        fields = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                  for k, v in self._fields().items()}
        return {**fields, "input_unit": self.input_unit, "output_unit": self.output_unit}

    @classmethod
    def from_dict(cls, doc: dict[str, Any]):
        """The model of :meth:`to_dict`'s fields; the file keys of :mod:`hystcomp.model_io`
        (``format``, ``schema_version``, ``model_type``, ``provenance``) are ignored.

        Raises
        ------
        DataFileError
            A missing or unknown field, or a field of the wrong kind (a unit must be a str, a
            list a list of finite numbers, anything else a number or, where the constructor's
            default is None, null). The constructor validates the values.
        """
        if not isinstance(doc, dict):
            raise TypeError(f"doc of {cls.__name__}.from_dict must be a dict; got "
                            f"{type(doc).__name__}")
        params = dict(list(inspect.signature(cls.__init__).parameters.items())[1:])
        fields = {k: v for k, v in doc.items() if k not in RESERVED_KEYS}
        unknown = sorted(set(fields) - set(params))
        if unknown:
            raise DataFileError(f"unknown field {unknown[0]!r} of {cls.__name__}; expected "
                                f"fields {sorted(params)}")
        kwargs = {}
        for name, p in params.items():
            if name not in fields:
                if p.default is inspect.Parameter.empty:
                    raise DataFileError(f"missing field {name!r} of {cls.__name__}")
            elif fields[name] is None and p.default is None:
                kwargs[name] = None
            elif name.endswith("_unit"):
                kwargs[name] = str_field(fields, name)
            elif isinstance(fields[name], list):
                kwargs[name] = number_list(fields, name)
            else:
                kwargs[name] = number_field(fields, name)
        return cls(**kwargs)

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self.to_dict() == other.to_dict()

    __hash__ = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_state={self.n_state})"


class PIPartModel(KernelModel):
    """A model built on a classical PI part ``self.play`` (without offset) and its
    compensator, the two forms of one kernel (:class:`~hystcomp.models.PICreepModel`,
    :class:`~hystcomp.models.HammersteinModel`, :class:`~hystcomp.models.PIPolyModel`).

    The forward form (``_inverse_form`` False) runs the plays of ``self.play``; the inverse
    form runs those of its exact inverse (:meth:`PIModel.inverse`), so building a compensator
    checks that the forward model is compensable (``check_invertible``). The state starts with
    the PI part's ``n_operators`` plays; the rest (lags, past samples) is the same in both
    forms.
    """

    _inverse_form = False
    play: Any

    def _kernel_play(self):
        """The PI part the kernel runs: ``self.play``, or its inverse in the inverse form."""
        if not self._inverse_form:
            return self.play
        self.check_invertible()
        return self.play.inverse()

    @property
    def n_operators(self) -> int:
        """Number of plays ``n`` of the PI part."""
        return self.play.n_operators

    def _paired(self, cls):
        """``cls``, the other form, with these parameters and the units swapped."""
        return cls(**self._fields(), input_unit=self.output_unit, output_unit=self.input_unit)

    def _paired_state(self, state) -> np.ndarray:
        """The other form's state matching ``state``: the plays mapped by
        :meth:`PIModel.inverse_state` of the PI part this form runs, the rest as it is."""
        s = self._checked_state(state, True)
        n = self.play.n_operators
        return np.concatenate((self._kernel_play().inverse_state(s[:n]), s[n:]))
