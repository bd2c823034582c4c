"""The compiled contract that models, plants and controllers share.

Every runtime object offers ``kernel()``: a :class:`Kernel`, i.e. a numba ``njit`` step
function, its parameters (a tuple the step never modifies) and its initial state (a flat,
C-contiguous float64 array that the step updates in place; callers copy it before use).

Step signatures
---------------
model       ``step(x, params, state) -> y``     (an inverse is a model too: x = desired output)
plant       ``step(u, params, state) -> y``     (noise-free; measurement noise is the caller's)
controller  ``step(r, y, params, state) -> u``  with ``params = (theta, fixed)``

A controller's ``theta`` is a 1-D float64 array holding its tunable parameters in the order of
``controller.tunable`` (empty for a controller with none); ``fixed`` is anything else the step
needs. Loops over many parameter rows (batched tuning) replace ``theta`` only.

The anchors of this shape are python-control's ``nlsys(updfcn, outfcn, params)`` and scipy's
``lfilter(zi) -> zf``: explicit parameters, explicit state, one step function.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Kernel"]


@dataclass(frozen=True)
class Kernel:
    """A compiled step function with its parameters and initial state.

    Attributes
    ----------
    step : numba dispatcher
        The step function (signature by role, see the module docstring).
    params : tuple
        Numba-compatible values (arrays, floats, nested tuples, other step functions).
    initial_state : ndarray, shape (n_state,)
        Flat float64 state at the start; never modified by the step (callers copy it).
    """

    step: Any
    params: tuple
    initial_state: np.ndarray
