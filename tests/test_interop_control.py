"""python-control interop: converted closed loops equal hystcomp.simulate; LTI round trips."""

from __future__ import annotations

import numpy as np
import pytest

import hystcomp as hc
from hystcomp.experiments import identification_excitation, identify_inverse, record

ct = pytest.importorskip("control")
hci = pytest.importorskip("hystcomp.interop.control")

TS = 1e-4


def _reference(n: int, frequency: float = 8.0) -> np.ndarray:
    """One-sided sine from rest, 0..0.9 mm."""
    return 0.45 - 0.45 * np.cos(2 * np.pi * frequency * np.arange(n) * TS)


@pytest.fixture(scope="module")
def msma_hybrid():
    """MSMA plant (noise-free) and a hybrid controller on an inverse identified from its data."""
    data = record(hc.MSMAActuator(noise_rms=0.0), identification_excitation((0.0, 0.7), TS))
    inverse = identify_inverse(data, n_operators=60, solver="seminormal").model
    pid = hc.PID(0.3, 200.0, 1e-5, TS, u_min=0.0, u_max=0.7)
    return hc.MSMAActuator(noise_rms=0.0), hc.HybridController(inverse, pid, u_min=0.0,
                                                               u_max=0.7)


def _pi_plant_and_controller():
    model = hc.PIModel(0.6, [0.0, 0.2, 0.4], [0.3, 0.2, 0.1])
    plant = hc.PIPlant(model, input_range=(-2.0, 2.0))
    ctrl = hc.HybridController(model.inverse(), hc.PID(0.5, 300.0, 0.0, TS, u_min=-2.0,
                                                       u_max=2.0))
    return plant, ctrl


def _respond(system, signals):
    n = len(signals[0])
    return ct.input_output_response(system, np.arange(n) * TS, np.vstack(signals))


def test_closed_loop_equals_simulate_on_msma(msma_hybrid):
    plant, ctrl = msma_hybrid
    r = _reference(1200)
    expected = hc.simulate(plant, ctrl, r)
    assert expected.engine == "compiled"
    loop = hci.closed_loop_system(plant, ctrl)
    assert loop.dt == plant.sample_time
    out = _respond(loop, [r, np.zeros_like(r), np.zeros_like(r)]).outputs
    np.testing.assert_allclose(out[0], expected.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[1], expected.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[2], expected.e, rtol=0, atol=1e-12)
    # the loop tracks (so the comparison is not between two idle signals)
    assert np.max(np.abs(expected.y)) > 0.8 and expected.metrics["rmse"] < 0.05


def test_closed_loop_equals_simulate_on_pi_plant_with_disturbances():
    plant, ctrl = _pi_plant_and_controller()
    n = 800
    t = np.arange(n) * TS
    r = 0.8 * np.sin(2 * np.pi * 20 * t)
    rng = np.random.default_rng(5)
    d_in = 0.05 * rng.standard_normal(n)
    d_out = 0.02 * rng.standard_normal(n)
    loop = hci.closed_loop_system(plant, ctrl)
    assert loop.dt == TS and loop.name == "closed_loop"  # PIPlant has no sample time: the PID's
    named = hci.closed_loop_system(plant, ctrl, sample_time=2 * TS, name="cl", history=3)
    assert named.dt == 2 * TS and named.name == "cl"
    c = hci.controller_system(ctrl, sample_time=3 * TS, name="pid")
    assert c.dt == 3 * TS and c.name == "pid" and c.input_labels == ["r", "y"]
    # simulate takes one disturbance entry at a time: an input-only and an output-only run
    got_in = _respond(loop, [r, d_in, 0 * r]).outputs
    sim_in = hc.simulate(plant, ctrl, r, hc.signals.Disturbance(t, d_in, "input"))
    np.testing.assert_allclose(got_in[0], sim_in.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_in[1], sim_in.u, rtol=0, atol=1e-12)
    loop_y0 = hci.closed_loop_system(plant, ctrl, initial_measurement=0.3)
    got_out = _respond(loop_y0, [r, 0 * r, d_out]).outputs
    sim_out = hc.simulate(plant, ctrl, r, d_out, initial_measurement=0.3)
    np.testing.assert_allclose(got_out[0], sim_out.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_out[1], sim_out.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_out[2], r - sim_out.y, rtol=0, atol=1e-12)
    # the first command sees e(0) = r(0) - 0.3 instead of 0: the initial measurement is used
    assert got_out[1][0] != got_in[1][0]


def test_noise_of_the_plant_copy_matches_a_fresh_plant():
    model = hc.PIModel(1.0, [0.0, 0.3], [0.4, 0.2])
    ctrl = hc.PID(0.4, 100.0, 0.0, TS)
    r = _reference(400)
    loop = hci.closed_loop_system(hc.PIPlant(model, noise_rms=0.01, seed=7), ctrl)
    got = _respond(loop, [r, 0 * r, 0 * r]).outputs[0]
    expected = hc.simulate(hc.PIPlant(model, noise_rms=0.01, seed=7), ctrl, r).y
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_interconnection_with_an_lti_delay_equals_simulate():
    plant, ctrl = _pi_plant_and_controller()
    n = 300
    r = 0.8 * np.sin(2 * np.pi * 20 * np.arange(n) * TS)
    p = hci.plant_system(plant, sample_time=TS)
    c = hci.controller_system(ctrl)
    delay = ct.ss(0, 1, 1, 0, TS, inputs="y", outputs="y_meas", name="delay")
    loop = ct.interconnect([c, p, delay], connections=[["plant.u", "controller.u"],
                                                       ["delay.y", "plant.y"],
                                                       ["controller.y", "delay.y_meas"]],
                           inplist=["controller.r"], outlist=["plant.y", "controller.u"], dt=TS)
    assert loop.state_labels == ["controller_handle", "plant_handle", "delay_x[0]"]
    x0 = [0.0, 0.0, r[0]]  # y_meas(-1) = r(0)
    out = ct.input_output_response(loop, np.arange(n) * TS, r, initial_state=x0).outputs
    expected = hc.simulate(plant, ctrl, r)
    np.testing.assert_allclose(out[0], expected.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[1], expected.u, rtol=0, atol=1e-12)


def test_plant_system_equals_plant_simulate_and_leaves_the_plant_alone():
    plant = hc.MSMAActuator(noise_rms=0.0)
    u = np.linspace(0.0, 0.7, 200) ** 1.5
    out = ct.input_output_response(hci.plant_system(plant), np.arange(u.size) * TS, u).outputs
    np.testing.assert_allclose(out, hc.MSMAActuator(noise_rms=0.0).simulate(u), rtol=0,
                               atol=1e-12)
    # the plant itself was not stepped: it still responds like a fresh one
    fresh = hc.MSMAActuator(noise_rms=0.0)
    assert [plant.step(v) for v in (0.5, 0.3)] == [fresh.step(v) for v in (0.5, 0.3)]


def test_expired_handle_and_missing_sample_time_are_refused():
    sys = hci.plant_system(hc.PIPlant(hc.PIModel(1.0, [0.0], [1.0])), sample_time=TS, history=2)
    for k in range(4):
        sys._out(0.0, [float(k)], [0.1])  # 1..4 created, 1 and 2 expired
        sys._rhs(0.0, [float(k)], [0.1])
    with pytest.raises(hc.ValidationError, match="handle 1.0 .* unknown or expired"):
        sys._out(0.0, [1.0], [0.5])
    with pytest.raises(hc.ValidationError, match="sample_time of plant_system is required"):
        hci.plant_system(hc.PIPlant(hc.PIModel(1.0, [0.0], [1.0])))
    with pytest.raises(TypeError, match="plant of plant_system must have reset"):
        hci.plant_system(object(), sample_time=TS)
    with pytest.raises(hc.ValidationError, match="history of controller_system"):
        hci.controller_system(hc.PID(1, 0, 0, TS), history=0)


# -- linear dynamics ------------------------------------------------------------------------
def _step_lti(dyn: hc.LinearDynamics, v: np.ndarray) -> np.ndarray:
    """The definition y_k = C s_{k+1} + D v_k, s_{k+1} = A s_k + B v_k from s_0 = 0."""
    s = np.zeros(dyn.order)
    y = np.empty(v.size)
    for k, vk in enumerate(v):
        s = dyn.a @ s + dyn.b * vk
        y[k] = dyn.c @ s + dyn.d * vk
    return y


@pytest.mark.parametrize("dyn", [hc.LinearDynamics.second_order(400.0, 0.7, TS, gain=1.3),
                                 hc.LinearDynamics.first_order(1e-3, TS, gain=2.0),
                                 hc.LinearDynamics(np.array([[0.5, 0.1], [0.0, 0.2]]),
                                                   [1.0, 0.5], [0.3, -1.0], 0.25)])
def test_lti_round_trip(dyn):
    v = np.random.default_rng(0).standard_normal(300)
    t = np.arange(v.size) * TS
    s = hci.to_ss(dyn, TS)
    assert s.dt == TS
    # python-control's response of the converted system is the LinearDynamics definition
    np.testing.assert_allclose(ct.forced_response(s, t, v).outputs, _step_lti(dyn, v),
                               rtol=0, atol=1e-12)
    back = hci.from_ss(s)
    for name in ("a", "b", "c"):
        np.testing.assert_allclose(getattr(back, name), getattr(dyn, name), rtol=0, atol=1e-12)
    assert abs(back.d - dyn.d) <= 1e-12
    via_tf = hci.from_tf(hci.to_tf(dyn, TS))
    np.testing.assert_allclose(_step_lti(via_tf, v), _step_lti(dyn, v), rtol=0, atol=1e-12)
    assert abs(via_tf.dc_gain - dyn.dc_gain) <= 1e-12


def test_from_ss_realises_a_singular_a_exactly():
    # pure delay y_k = v_{k-1}: C' = 1 is not in the row space of A = 0
    delay = ct.ss(0.0, 1.0, 1.0, 0.0, TS)
    dyn = hci.from_ss(delay)
    assert dyn.order == 2
    v = np.arange(1.0, 6.0)
    np.testing.assert_array_equal(_step_lti(dyn, v), [0.0, 1.0, 2.0, 3.0, 4.0])
    # a static gain (no state)
    assert hci.from_ss(ct.ss([], [], [], 3.0, TS)).order == 0


def test_lti_conversion_refuses_bad_systems():
    with pytest.raises(hc.ValidationError, match="discrete with dt > 0; got dt = 0"):
        hci.from_ss(ct.ss(-1.0, 1.0, 1.0, 0.0))
    with pytest.raises(hc.ShapeError, match="SISO; got 2 inputs and 1 outputs"):
        hci.from_ss(ct.ss(np.eye(2) * 0.5, np.eye(2), [[1.0, 1.0]], [[0.0, 0.0]], TS))
    with pytest.raises(TypeError, match="control.TransferFunction"):
        hci.from_tf(ct.ss(0.5, 1.0, 1.0, 0.0, TS))
    with pytest.raises(TypeError, match="dynamics of to_ss must be LinearDynamics"):
        hci.to_ss("G", TS)
    with pytest.raises(hc.ValidationError, match="sample_time of to_ss"):
        hci.to_ss(hc.LinearDynamics.identity(), 0.0)
