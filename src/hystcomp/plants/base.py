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
plant's own seeded generator, and callers add it to the kernel output.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._kernels.plants import simulate_kernel
from .._validation import as_float, as_signal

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
    ``output_unit``; they may override :meth:`measurement_noise` (default: none).
    """

    input_range: tuple[float, float] = (-np.inf, np.inf)
    input_unit: str = ""
    output_unit: str = ""

    def __init__(self) -> None:
        self._kernel = self.kernel()
        self._state = self._kernel.initial_state.copy()

    def kernel(self) -> PlantKernel:  # pragma: no cover - abstract
        raise NotImplementedError

    def measurement_noise(self, n: int) -> np.ndarray:
        """``n`` samples of measurement noise from the plant's generator (zeros by default)."""
        return np.zeros(n)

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
