"""RPT (Gestelt eq. 4-5): gains, poles, drag compensation, integrator and anti-windup, vectorization."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control import (
    RptConfig,
    hover_drag_coefficients,
    make_controller,
    rpt_acceleration,
    rpt_axis_gains,
    rpt_gains,
)
from gcs.geometry import quat_to_rotation
from gcs.sim_agents.drag import rotor_drag_acceleration
from gcs.types import GRAVITY_M_S2, QuadState, TrajectorySample
from gcs.vehicle import VehicleParams, load_vehicle

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def nuswarm() -> VehicleParams:
    return VehicleParams.repeat(load_vehicle("nuswarm"), 1)


def _config(**overrides) -> RptConfig:
    axis = {"omega_n": 2.0, "zeta": 0.5, "k_i": 1.0, "eps": 0.5}
    data = {"xy": axis, "z": {"omega_n": 1.0, "zeta": 1.0, "k_i": 0.0, "eps": 0.25}, **overrides}
    return RptConfig.model_validate(data)


def test_gains_equal_hand_computed_values():
    # omega_n 2, zeta 0.5, k_i 1, eps 0.5: F_I = 1*4/0.125, F_P = (4 + 2*0.5*2*1)/0.25, F_V = (2*0.5*2 + 1)/0.5.
    assert rpt_axis_gains(2.0, 0.5, 1.0, 0.5) == pytest.approx((32.0, 24.0, 6.0))
    gains = rpt_gains(_config(integral_limit_m_s2=4.0))
    np.testing.assert_allclose(gains.integral, [32.0, 32.0, 0.0])
    np.testing.assert_allclose(gains.position, [24.0, 24.0, 16.0])
    np.testing.assert_allclose(gains.velocity, [6.0, 6.0, 8.0])
    np.testing.assert_allclose(gains.integral_bound, [4.0 / 32.0, 4.0 / 32.0, 0.0])


@settings(max_examples=40, deadline=None)
@given(
    omega_n=st.floats(0.2, 5.0),
    zeta=st.floats(0.2, 2.0),
    k_i=st.floats(0.05, 3.0),
    eps=st.floats(0.05, 2.0),
)
def test_error_dynamics_have_the_designed_poles(omega_n, zeta, k_i, eps):
    f_i, f_p, f_v = rpt_axis_gains(omega_n, zeta, k_i, eps)
    # e''' + F_V e'' + F_P e' + F_I e = 0 must factor as (s + k_i/eps)(s^2 + 2 zeta w s + w^2), w = omega_n/eps.
    w = omega_n / eps
    expected = np.polymul([1.0, k_i / eps], [1.0, 2 * zeta * w, w * w])
    np.testing.assert_allclose([1.0, f_v, f_p, f_i], expected, rtol=1e-12)
    assert np.all(np.roots([1.0, f_v, f_p, f_i]).real < 0)


def test_drag_acceleration_opposes_in_plane_velocity_only():
    level = np.eye(3)[None]
    drag = np.array([[0.6, 0.4]])
    np.testing.assert_allclose(rotor_drag_acceleration(level, drag, np.array([[2.0, -1.0, 5.0]])), [[-1.2, 0.4, 0.0]])
    # Rolled 90 degrees about x: body y is world z, so world z velocity meets d_y.
    rolled = quat_to_rotation(np.array([[np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]]))
    np.testing.assert_allclose(
        rotor_drag_acceleration(rolled, drag, np.array([[0.0, 0.0, 1.0]])), [[0, 0, -0.4]], atol=1e-12
    )


def test_hover_drag_coefficient_of_the_vehicle_config():
    vehicle = load_vehicle("nuswarm")
    params = VehicleParams.repeat(vehicle, 2)
    expected = 4 * vehicle.rotor.rotor_drag_coefficient * vehicle.hover_rotor_speed_rad_s / vehicle.mass_kg
    np.testing.assert_allclose(hover_drag_coefficients(params), expected)
    assert expected == pytest.approx(0.63, abs=0.01)


def test_setpoint_is_feedforward_plus_drag_compensation_at_zero_error(nuswarm):
    state = QuadState.at_rest(np.array([[1.0, 0.0, 1.0]]))
    state = QuadState(
        state.position, np.array([[0.0, 4.5, 0.0]]), state.quaternion, state.body_rates, state.rotor_speeds
    )
    reference = TrajectorySample(
        position=state.position, velocity=state.velocity, acceleration=np.array([[-13.5, 0.0, 0.0]]), yaw=np.zeros(1)
    )
    gains = rpt_gains(_config())
    plain, integral = rpt_acceleration(state, reference, np.zeros((1, 3)), gains, 0.02)
    np.testing.assert_allclose(plain, reference.acceleration)
    np.testing.assert_allclose(integral, 0.0)
    d = np.array([[0.63, 0.63]])
    compensated, _ = rpt_acceleration(state, reference, np.zeros((1, 3)), gains, 0.02, drag_1_s=d)
    # Velocity is in the rotor plane of the reference attitude (tilted about y), so the full d v is added.
    np.testing.assert_allclose(compensated - plain, [[0.0, 0.63 * 4.5, 0.0]], atol=1e-12)


def test_integral_accumulates_and_is_clamped():
    gains = rpt_gains(_config(integral_limit_m_s2=2.0))
    state = QuadState.at_rest(np.zeros((1, 3)))
    reference = TrajectorySample.hold(np.array([[0.1, -10.0, 0.0]]))
    _, integral = rpt_acceleration(state, reference, np.zeros((1, 3)), gains, 0.1)
    np.testing.assert_allclose(integral[0, 0], 0.01)
    assert integral[0, 1] == pytest.approx(-2.0 / 32.0)  # clamped: |F_I * integral| <= 2 m/s^2
    assert integral[0, 2] == 0.0  # k_i = 0 on z: no integral at all


def test_controller_is_vectorized_and_resets_selected_agents(nuswarm):
    rng = np.random.default_rng(3)
    count = 5
    params = VehicleParams.repeat(load_vehicle("nuswarm"), count)
    controller = make_controller("rpt", params)
    single = make_controller("rpt", nuswarm)
    state = QuadState.at_rest(rng.normal(size=(count, 3)))
    reference = TrajectorySample.hold(np.zeros((count, 3)))
    batch = controller.compute(state, reference, 0.02)
    for i in range(count):
        one = single.compute(
            QuadState.at_rest(state.position[i : i + 1]), TrajectorySample.hold(np.zeros((1, 3))), 0.02
        )
        single.reset()
        np.testing.assert_allclose(batch.thrust[i], one.thrust[0])
        np.testing.assert_allclose(batch.quaternion[i], one.quaternion[0])
    integral = controller.integral
    assert integral is not None and np.all(np.abs(integral).sum(axis=1) > 0)
    mask = np.array([True, False, True, False, False])
    controller.reset(mask)
    after = controller.integral
    assert after is not None
    np.testing.assert_allclose(after[mask], 0.0)
    np.testing.assert_allclose(after[~mask], integral[~mask])
    controller.reset()
    np.testing.assert_allclose(controller.integral, 0.0)


def test_hover_command_is_weight_and_level(nuswarm):
    controller = make_controller("rpt", nuswarm)
    state = QuadState.at_rest(np.array([[0.0, 0.0, 1.0]]), yaw_rad=0.7)
    command = controller.compute(state, TrajectorySample.hold(state.position, 0.7), 0.02)
    np.testing.assert_allclose(command.thrust, nuswarm.mass * GRAVITY_M_S2)
    np.testing.assert_allclose(np.abs(command.quaternion @ state.quaternion[0]), 1.0, atol=1e-12)
    np.testing.assert_allclose(command.body_rates, 0.0)
    assert command.torque is None
