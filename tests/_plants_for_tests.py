"""Plants for the control tests.

``StaticPIPlant`` builds the compiled :class:`~hystcomp.plants.PIPlant` on a small demo model;
``PythonPIPlant`` is the same plant as a plain Python object with ``reset()``/``step()`` only,
for the any-plant path.
"""

from __future__ import annotations

import numpy as np

from hystcomp.models import PIModel
from hystcomp.plants import PIPlant


def demo_model(n: int = 8) -> PIModel:
    """A small invertible PI model: p0 = 0.5, decaying positive weights on [0, 0.4)."""
    r = np.linspace(0.0, 0.4, n, endpoint=False)
    return PIModel(0.5, r, 0.6 * np.exp(-5.0 * r) / n * 4.0, input_unit="T", output_unit="mm")


def StaticPIPlant(model: PIModel | None = None, input_range=(-np.inf, np.inf),  # noqa: N802
                  noise_std: float = 0.0, seed: int = 0) -> PIPlant:
    """The built-in :class:`~hystcomp.plants.PIPlant` on :func:`demo_model` by default."""
    return PIPlant(demo_model() if model is None else model, input_range,
                   noise_rms=noise_std, seed=seed)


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


def stream_loop(plant, controller, reference, unchecked: bool = False) -> np.ndarray:
    """The commands of the loop stepped by hand from reset: ``u(k) = controller.step(r(k),
    y(k-1))``, ``y(-1) = r(0)`` (the default initial measurement of ``simulate``)."""
    controller.reset()
    plant.reset()
    step = controller.step_unchecked if unchecked else controller.step
    ym, u = float(reference[0]), []
    for rk in reference:
        u.append(step(float(rk), ym))
        ym = plant.step(u[-1])
    return np.array(u)
