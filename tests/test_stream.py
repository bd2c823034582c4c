"""``model.stream()``: a streaming object per model that owns its state, over the model's kernel."""

from __future__ import annotations

import numpy as np
import pytest

from hystcomp.errors import ValidationError
from hystcomp.models import (DuhemOscillatorModel, HammersteinModel, HystereticOscillatorModel,
                             ModelStream, PICreepModel, PIModel, PIPolyModel, RatePIModel,
                             StaticHammersteinModel, StopPIModel)

from .test_families_product import _forward_models as _family_models


def _forward_models() -> dict:
    """The families of the product test (modified, generalized, KP, Preisach), PI forms, PI
    with creep, the rate-dependent PI (monotone, and fast: kappa = 20, not monotone), the
    Hammerstein model (a second-order G with a zero at -2/3), the Hammerstein model over a
    static family (the modified PI below, then a first-order G; the KP below behind a 2 ms
    input lag, then the same G) and the PI with a quadratic
    output map (rising on the walk's polarisations, v* = -0.125 below them)."""
    families = _family_models()
    return {"pi": PIModel(1.0, [0.0, 0.2, 0.5], [0.4, -0.2, 0.3], 0.1),
            "stop-pi": StopPIModel(0.5, [0.1, 0.3], [0.4, 0.2], -0.05),
            "pi-creep": PICreepModel(1.0, [0.0, 0.2, 0.5], [0.4, -0.2, 0.3], [0.5, 20.0, 300.0],
                                     [0.1, 0.05, 0.2], 1e-3, 0.1),
            "rate-pi": RatePIModel(1.0, [0.0, 0.2, 0.5], [0.4, -0.2, 0.3], 5e-4, 1e-3, 0.1),
            "rate-pi-fast": RatePIModel(1.0, [0.0, 0.2, 0.5], [0.4, 0.2, 0.3], 2e-2, 1e-3),
            "hammerstein": HammersteinModel(1.0, [0.0, 0.2, 0.5], [0.4, -0.2, 0.3],
                                            [-1.0, 0.25], [0.15, 0.1], 1e-3, 0.1),
            "hammerstein-static": StaticHammersteinModel(families["mpi"], [-0.5], [0.5], 1e-3,
                                                         0.1),
            "hammerstein-lag": StaticHammersteinModel(families["kp"], [-0.5], [0.5], 1e-3, 0.1,
                                                      input_time_constant=2e-3),
            "pi-poly": PIPolyModel(1.0, [0.0, 0.2, 0.5], [0.4, -0.2, 0.3], [0.2, 0.8], 0.1),
            **families}


FORWARD = _forward_models()
#: every model with a kernel: the forward families and their inverses (PI and stop PI invert
#: to their own class, PI with creep, modified and generalized PI to their inverse classes,
#: the others to the bisection inverse)
MODELS = {**FORWARD, **{f"{k}-inverse": m.inverse() for k, m in FORWARD.items()}}
#: forward models without an inverse: the hysteretic oscillator (a 5 Hz mass on a softening
#: PI spring, driven by the walk as a force) and the Duhem oscillator (the same mass on a
#: spring with a Duhem force whose slope falls with z on rising branches and rises on falling
#: ones, three knots over a range the walk crosses both ends of)
NO_INVERSE = {"hysteretic-oscillator": HystereticOscillatorModel(
    0.01, 0.5, 10.0, [0.0, 0.02, 0.05], [5.0, -3.0, -2.0], 1e-3),
    "duhem-oscillator": DuhemOscillatorModel(0.01, 0.5, 10.0, [8.0, 5.0, 1.0], [1.0, 5.0, 8.0],
                                             [0.01, 0.2], 1e-3)}
MODELS.update(NO_INVERSE)
#: models whose inverse is exact: analytical, or bisection on a strictly increasing map (not
#: the generalized PI with different envelopes, whose batch inverse misses too, nor the
#: Preisach staircase, nor the fast rate-dependent PI, whose inverse reaches each output by
#: another input)
EXACT = ("pi", "stop-pi", "pi-creep", "rate-pi", "hammerstein", "hammerstein-static",
         "hammerstein-lag", "pi-poly", "mpi", "gpi", "kp")


def _inputs(key: str, n: int = 400, seed: int = 0) -> list[float]:
    """A random walk in [0.02, 0.98] (inside every input range); for an inverse, the forward
    model's output along it (a reachable target)."""
    rng = np.random.default_rng(seed)
    x = np.clip(0.5 + np.cumsum(rng.normal(0.0, 0.08, n)), 0.02, 0.98)
    if key.endswith("-inverse"):
        x = FORWARD[key.removesuffix("-inverse")](x)
    return [float(v) for v in x]


def _flat(model, state) -> np.ndarray:
    """The kernel state a model state maps to (compares states of every format)."""
    return model.kernel(state).initial_state


@pytest.mark.parametrize("key", list(MODELS))
def test_stream_equals_the_batch_call_bitwise_and_resets(key):
    model, x = MODELS[key], _inputs(key)
    stream = model.stream()
    assert isinstance(stream, ModelStream)
    y = np.array([stream.step(v) for v in x])
    assert np.array_equal(y, model(x))
    stream.reset()
    assert np.array_equal([stream.step_unchecked(v) for v in x], y)
    stream.reset()
    assert np.array_equal(_flat(model, stream.state), model.kernel().initial_state)


@pytest.mark.parametrize("key", list(MODELS))
def test_stream_from_a_state_continues_a_run_and_its_state_is_a_copy(key):
    model, x = MODELS[key], _inputs(key, seed=1)
    head, tail = x[:150], x[150:]
    y_head, s_head = model.run(head)
    stream = model.stream(s_head)
    y_tail = [stream.step(v) for v in tail]
    y_all, s_all = model.run(x)
    assert np.array_equal(y_tail, y_all[150:])
    assert np.array_equal(_flat(model, stream.state), _flat(model, s_all))
    # the state is a copy: changing it does not change the stream, and it restarts a run
    state = stream.state
    before = _flat(model, stream.state)
    arr = getattr(state, "outputs", state)
    arr[:] = 0.25
    assert np.array_equal(_flat(model, stream.state), before)
    # reset returns to the start state given, not to rest
    stream.reset()
    assert np.array_equal([stream.step(v) for v in tail], y_tail)


@pytest.mark.parametrize("bad, message", [
    (float("nan"), "x of PIModel.stream must be finite; got nan"),
    (float("inf"), "x of PIModel.stream must be finite; got inf"),
    (-np.inf, "x of PIModel.stream must be finite; got -inf"),
    ("0.5", "x of PIModel.stream must be a real number; got '0.5' of type str"),
    (np.array([0.5]), r"x of PIModel.stream must be a real number; got array\(\[0.5\]\) of "
                      "type ndarray"),
    (None, "x of PIModel.stream must be a real number; got None of type NoneType"),
    (True, "x of PIModel.stream must be a real number; got True of type bool"),
])
def test_stream_refuses_a_bad_input_and_keeps_its_state(bad, message):
    model = MODELS["pi"]
    stream = model.stream()
    stream.step(0.7)
    before = _flat(model, stream.state)
    with pytest.raises(ValidationError, match=message):
        stream.step(bad)
    assert np.array_equal(_flat(model, stream.state), before)


def test_stream_takes_numpy_and_int_scalars_as_floats():
    model = MODELS["stop-pi"]
    a, b = model.stream(), model.stream()
    for v in (np.float64(0.3), 1, np.float32(0.5), np.int64(0)):
        assert a.step(v) == b.step(float(v))


def test_stream_refuses_a_bad_start_state():
    with pytest.raises(ValidationError, match="state of PIModel"):
        MODELS["pi"].stream(np.array([0.0, np.nan, 0.0]))


@pytest.mark.parametrize("key", EXACT)
def test_inverse_stream_after_forward_stream_is_the_identity(key):
    model, x = FORWARD[key], _inputs(key, seed=2)
    forward, inverse = model.stream(), model.inverse().stream(model.inverse_state())
    back = np.array([inverse.step(forward.step(v)) for v in x])
    np.testing.assert_allclose(back, x, rtol=0.0, atol=1e-9)
