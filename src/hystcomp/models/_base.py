"""Shared parameter handling of the operator-superposition models."""

from __future__ import annotations

import numpy as np

from .._validation import as_float, as_signal, as_thresholds, as_vector, check_same_length


class OperatorSuperposition:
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

    # -- evaluation: subclasses provide _checked_state(state, check_finite) and _run(xs, state)
    def run(self, x, state=None):
        """Evaluate on the signal ``x``; returns ``(y, final_state)``. ``state`` is not modified.

        Parameters
        ----------
        x : array_like, shape (T,)
            Input signal (1-D, finite, non-empty).
        state : optional
            Initial operator state (see :meth:`initial_state`); zero by default.
        """
        name = type(self).__name__
        return self._run(as_signal(x, "x", name), self._checked_state(state, True))

    def __call__(self, x, state=None) -> np.ndarray:
        """Output only: ``model(x) == model.run(x)[0]``."""
        return self.run(x, state)[0]

    def step(self, x_k: float, state=None):
        """One sample through the batch kernel; returns ``(y_k, new_state)``.

        A float64 state array returned by :meth:`run` or :meth:`step` is taken without the
        finiteness scan (the real-time fast path); other states are validated in full.
        """
        xs = np.array([as_float(x_k, "x_k", type(self).__name__)])
        y, new_state = self._run(xs, self._checked_state(state, False))
        return float(y[0]), new_state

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
