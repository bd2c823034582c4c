"""The plant protocol and the contract between built-in plants and compiled loops.

A *plant* is any object with ``reset()`` and ``step(u) -> y``. Controllers, identification
experiments and tuning accept any such object (a Python loop drives it).

A *compiled plant* additionally exposes :meth:`CompiledPlant.kernel`, a :class:`PlantKernel`
whose ``step`` is a numba ``njit`` function. Compiled loops (batch simulation, the closed loop,
batched tuning) call that function directly, so a built-in plant runs at compiled speed and its
batch ``simulate`` equals stepping exactly.

Kernel contract
---------------
``step(u, params, state) -> y``
    ``u`` float (the commanded input; the kernel saturates it to the input range itself),
    ``params`` a tuple of numba-compatible values (arrays, floats) that the kernel never
    modifies, ``state`` a 1-D C-contiguous float64 array updated in place. Returns the
    noise-free output. Deterministic: the same ``(u, params, state)`` gives the same result.

Measurement noise is not part of the kernel: ``plant.measurement_noise(n)`` draws it from the
plant's own seeded generator, and callers add it to the kernel output. The noise is
``noise_rms * rng.standard_normal(n)``; ``Generator.standard_normal`` draws samples one after
another from the bit stream, so ``n`` single draws equal one draw of ``n`` (tested): stepping and
batch simulation see the same noise sequence.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._kernels.plants import simulate_kernel
from .._validation import as_float, as_signal
from ..errors import ValidationError

__all__ = ["Plant", "PlantKernel", "CompiledPlant"]


@runtime_checkable
class Plant(Protocol):
    """Anything with ``reset()`` and ``step(u) -> y``."""

    def reset(self) -> None: ...

    def step(self, u: float) -> float: ...


@dataclass(frozen=True)
class PlantKernel:
    """A compiled plant: ``step(u, params, state) -> y`` plus its parameters and initial state."""

    step: Any
    params: tuple
    initial_state: np.ndarray


class CompiledPlant:
    """Base class of built-in plants: stepping and batch simulation through one kernel.

    Subclasses implement :meth:`kernel` and set ``input_range``, ``input_unit`` and
    ``output_unit``, then call ``super().__init__(noise_rms, seed)``.

    Parameters
    ----------
    noise_rms : float, default 0
        Standard deviation of the additive Gaussian measurement noise, in ``output_unit``.
    seed : int, numpy.random.Generator or None
        Seed of the plant's own noise generator (``numpy.random.default_rng(seed)``).
    """

    input_range: tuple[float, float] = (-np.inf, np.inf)
    input_unit: str = ""
    output_unit: str = ""

    def __init__(self, noise_rms: float = 0.0, seed=None) -> None:
        self.noise_rms = as_float(noise_rms, "noise_rms", type(self).__name__, low=0.0)
        self.rng = np.random.default_rng(seed)
        self._kernel = self.kernel()
        self._state = self._kernel.initial_state.copy()

    def kernel(self) -> PlantKernel:  # pragma: no cover - abstract
        raise NotImplementedError

    def measurement_noise(self, n: int) -> np.ndarray:
        """``n`` samples of measurement noise ``noise_rms * rng.standard_normal(n)``.

        Zeros (and no draw from the generator) when ``noise_rms == 0``.
        """
        if self.noise_rms == 0.0:
            return np.zeros(n)
        return self.noise_rms * self.rng.standard_normal(n)

    def _check_input_range(self, input_range) -> tuple[float, float]:
        """Validate ``(low, high)`` with ``low < high`` (infinite bounds allowed, NaN not)."""
        name = type(self).__name__
        try:
            low, high = (float(v) for v in input_range)
        except (TypeError, ValueError):
            raise ValidationError(f"input_range of {name} must be a pair (low, high); "
                                  f"got {input_range!r}") from None
        if np.isnan(low) or np.isnan(high) or not low < high:
            raise ValidationError(f"input_range of {name} must satisfy low < high; "
                                  f"got {input_range!r}")
        return low, high

    def reset(self) -> None:
        """Return to the initial state (the noise generator is not rewound)."""
        self._state = self._kernel.initial_state.copy()

    @property
    def state(self) -> np.ndarray:
        """A copy of the current flat kernel state."""
        return self._state.copy()

    def step(self, u: float) -> float:
        """Apply one input sample; returns the (noisy, if configured) measured output."""
        us = np.array([as_float(u, "u", type(self).__name__)])
        y = np.empty(1)
        simulate_kernel(self._kernel.step, self._kernel.params, self._state, us, y)
        return float(y[0] + self.measurement_noise(1)[0])

    def simulate(self, u) -> np.ndarray:
        """Apply the input sequence ``u`` from the current state; equals repeated :meth:`step`."""
        us = as_signal(u, "u", type(self).__name__)
        y = np.empty(us.size)
        simulate_kernel(self._kernel.step, self._kernel.params, self._state, us, y)
        return y + self.measurement_noise(us.size)
