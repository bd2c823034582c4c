"""Shared parameter handling of the operator-superposition models and the kernel models."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._kernels.plants import simulate_kernel
from .._validation import as_float, as_state_vector, as_thresholds, as_vector, check_same_length
from ..contract import Kernel
from ..errors import ValidationError
from ..operators import StreamingEvaluator


class OperatorSuperposition(StreamingEvaluator):
    """Common part of ``linear*x + sum_i w_i O_{r_i}[x] + offset`` models (O = play or stop)."""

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


def check_unit(value, name: str, owner: str) -> str:
    """A unit label: must be a str."""
    if not isinstance(value, str):
        raise TypeError(f"{name} of {owner} must be a str; got {type(value).__name__}")
    return value


def frozen(arr: np.ndarray) -> np.ndarray:
    """``arr`` made read-only (parameters are immutable once a model is built)."""
    arr.setflags(write=False)
    return arr


class KernelModel(StreamingEvaluator):
    """A model evaluated by one compiled step kernel (:class:`hystcomp.contract.Kernel`).

    Subclasses build ``self._kernel`` (a :class:`~hystcomp.contract.Kernel`) at the end of
    ``__init__`` and implement ``_fields()`` (the JSON-safe constructor arguments). ``run`` and
    ``step`` drive the kernel through :func:`hystcomp._kernels.plants.simulate_kernel`, so a
    chunked or streamed run equals one batch run bitwise. The state is a flat float64 array.
    """

    _kernel: Kernel
    input_unit: str = ""
    output_unit: str = ""

    def kernel(self) -> Kernel:
        """The compiled contract: ``step(x, params, state) -> y``, params, initial state."""
        k = self._kernel
        return Kernel(k.step, k.params, k.initial_state.copy())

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
        """JSON-safe parameters: ``{"model_type": class name, constructor arguments...}``."""
        fields = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                  for k, v in self._fields().items()}
        return {"model_type": type(self).__name__, **fields, "input_unit": self.input_unit,
                "output_unit": self.output_unit}

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        """Rebuild a model from :meth:`to_dict` output (the constructor validates the values)."""
        if not isinstance(d, dict):
            raise TypeError(f"d of {cls.__name__}.from_dict must be a dict; got "
                            f"{type(d).__name__}")
        if d.get("model_type") != cls.__name__:
            raise ValidationError(f"model_type of {cls.__name__}.from_dict must be "
                                  f"{cls.__name__!r}; got {d.get('model_type')!r}")
        kwargs = {k: v for k, v in d.items() if k != "model_type"}
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise ValidationError(f"d of {cls.__name__}.from_dict has wrong keys ({exc})") \
                from None

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self.to_dict() == other.to_dict()

    __hash__ = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_state={self.n_state})"
