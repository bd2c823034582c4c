"""Stand-in plants for the control tests until the plants branch (issue 4) is merged.

``StaticPIPlant`` is a compiled plant whose kernel evaluates a play-form PI model with input
saturation (the lead swaps it for ``hystcomp.plants.PIPlant`` at merge); ``PythonPIPlant`` is the
same plant as a plain Python object with ``reset()``/``step()`` only, for the any-plant path.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from hystcomp._kernels.operators import play_value
from hystcomp.models import PIModel
from hystcomp.plants import CompiledPlant, PlantKernel


@nb.njit(cache=True)
def _pi_plant_step(u, params, state):
    thresholds, weights, p0, offset, lo, hi = params
    x = min(hi, max(lo, u))
    acc = 0.0
    for i in range(thresholds.size):
        z = play_value(x, thresholds[i], state[i])
        state[i] = z
        acc += weights[i] * z
    return p0 * x + acc + offset


def demo_model(n: int = 8) -> PIModel:
    """A small invertible PI model: p0 = 0.5, decaying positive weights on [0, 0.4)."""
    r = np.linspace(0.0, 0.4, n, endpoint=False)
    return PIModel(0.5, r, 0.6 * np.exp(-5.0 * r) / n * 4.0, input_unit="T", output_unit="mm")


class StaticPIPlant(CompiledPlant):
    """y(k) = PI[sat(u)](k) (+ optional seeded Gaussian measurement noise)."""

    input_unit = "T"
    output_unit = "mm"

    def __init__(self, model: PIModel | None = None, input_range=(-np.inf, np.inf),
                 noise_std: float = 0.0, seed: int = 0) -> None:
        self.model = demo_model() if model is None else model
        self.input_range = (float(input_range[0]), float(input_range[1]))
        self.noise_std = noise_std
        self._rng = np.random.default_rng(seed)
        super().__init__()

    def kernel(self) -> PlantKernel:
        m = self.model
        params = (m.thresholds, m.weights, m.p0, m.offset, *self.input_range)
        return PlantKernel(_pi_plant_step, params, np.zeros(m.n_operators))

    def measurement_noise(self, n: int) -> np.ndarray:
        if self.noise_std == 0.0:
            return np.zeros(n)
        return self.noise_std * self._rng.standard_normal(n)


class PythonPIPlant:
    """The same static PI plant with only ``reset()`` and ``step(u)`` (no compiled kernel)."""

    def __init__(self, model: PIModel | None = None, input_range=(-np.inf, np.inf)) -> None:
        self.model = demo_model() if model is None else model
        self.input_range = input_range
        self.reset()

    def reset(self) -> None:
        self._z = self.model.initial_state()

    def step(self, u: float) -> float:
        x = min(self.input_range[1], max(self.input_range[0], u))
        y, self._z = self.model.step(x, self._z)
        return y
