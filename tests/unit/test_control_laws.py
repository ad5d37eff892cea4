"""PD, geometric and bounded laws and the shared thrust/attitude helpers, without the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.control import (
    BoundedConfig,
    GeometricConfig,
    body_rates_from_jerk,
    bounded_acceleration,
    geometric_control,
    limit_tilt,
    load_controller_config,
    make_controller,
    pd_roll_pitch,
    scaled_gains,
)
from gcs.control.references import Circle, Lemniscate
from gcs.geometry import attitude_from_acceleration, quat_from_euler, quat_to_rotation, vee
from gcs.types import GRAVITY_M_S2, QuadState, TrajectorySample
from gcs.vehicle import VehicleParams, load_vehicle

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def nuswarm() -> VehicleParams:
    return VehicleParams.repeat(load_vehicle("nuswarm"), 1)


def _body_z(quaternion: np.ndarray) -> np.ndarray:
    return quat_to_rotation(quaternion)[..., :, 2]


def test_pd_positive_x_acceleration_at_yaw_zero_tilts_body_z_toward_plus_x(nuswarm):
    controller = make_controller("pd", nuswarm)
    state = QuadState.at_rest(np.zeros((1, 3)))
    reference = TrajectorySample(
        position=np.zeros((1, 3)), velocity=np.zeros((1, 3)), acceleration=np.array([[1.0, 0, 0]]), yaw=np.zeros(1)
    )
    z = _body_z(controller.compute(state, reference, 0.02).quaternion)[0]
    assert z[0] > 0.05 and abs(z[1]) < 1e-12
    roll, pitch = pd_roll_pitch(np.array([[0.0, 1.0, 0.0]]), np.zeros(1), 1.0)
    assert roll[0] < 0 and pitch[0] == 0  # +y (north) needs a negative roll in FLU
    assert _body_z(quat_from_euler(roll, pitch, np.zeros(1)))[0, 1] > 0


@settings(max_examples=50, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), heading=st.floats(-math.pi, math.pi), magnitude=st.floats(0.1, 2.0))
def test_pd_tilts_toward_the_commanded_acceleration_at_any_yaw(yaw, heading, magnitude):
    acceleration = magnitude * np.array([[math.cos(heading), math.sin(heading), 0.0]])
    roll, pitch = pd_roll_pitch(acceleration, np.array([yaw]), 1.2)
    z = _body_z(quat_from_euler(roll, pitch, np.array([yaw])))[0]
    # Small angle: the horizontal part of body z points along the acceleration, about a / g long.
    np.testing.assert_allclose(z[:2] / z[2], acceleration[0, :2] / GRAVITY_M_S2, rtol=0.05, atol=2e-3)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (6, 3), elements=st.floats(-60, 60)), st.floats(0.1, 1.4))
def test_limit_tilt_keeps_the_thrust_inside_the_cone(thrust_acceleration, max_tilt):
    limited = limit_tilt(thrust_acceleration, max_tilt)
    tilt = np.arctan2(np.linalg.norm(limited[:, :2], axis=1), limited[:, 2])
    assert np.all(tilt <= max_tilt + 1e-9)
    assert np.all(limited[:, 2] > 0)
    inside = (thrust_acceleration[:, 2] > 2.0) & (
        np.arctan2(np.linalg.norm(thrust_acceleration[:, :2], axis=1), thrust_acceleration[:, 2]) < max_tilt
    )
    np.testing.assert_allclose(limited[inside], thrust_acceleration[inside])


@pytest.mark.parametrize(
    "reference",
    [
        Circle(radius_m=1.5, max_acceleration_m_s2=13.5, ramp_time_s=3.0),
        Circle(radius_m=1.0, speed_m_s=2.0, yaw_mode="tangent"),
        Lemniscate(period_s=4.0, yaw_mode="tangent"),
    ],
)
def test_feedforward_body_rates_are_the_rate_of_the_flatness_attitude(reference):
    t, h = np.array([0.8, 2.2, 3.7, 5.1]), 1e-5
    s = reference.sample(t)
    thrust, R = attitude_from_acceleration(s.acceleration, s.yaw)
    _, R_plus = attitude_from_acceleration(reference.sample(t + h).acceleration, reference.sample(t + h).yaw)
    _, R_minus = attitude_from_acceleration(reference.sample(t - h).acceleration, reference.sample(t - h).yaw)
    numeric = vee(np.swapaxes(R, -1, -2) @ (R_plus - R_minus) / (2 * h))
    np.testing.assert_allclose(body_rates_from_jerk(R, thrust, s.jerk, s.yaw, s.yaw_rate), numeric, atol=1e-6)


def test_geometric_gains_scale_with_mass_and_inertia(nuswarm):
    config = GeometricConfig()
    gains = scaled_gains(config, nuswarm)
    np.testing.assert_allclose(gains.position, 2.0 * 0.195)
    np.testing.assert_allclose(
        gains.attitude[0], 0.4 * np.array([3.9195e-4, 4.0515e-4, 6.3890e-4]) / [0.0081, 0.0081, 0.0142]
    )
    # Same closed-loop poles as the reference vehicle: gain / inertia is unchanged.
    np.testing.assert_allclose(gains.rate[0] / nuswarm.inertia[0], 0.08 / np.array([0.0081, 0.0081, 0.0142]))


def test_geometric_hover_needs_weight_and_no_moment(nuswarm):
    config = load_controller_config("geometric")
    assert isinstance(config, GeometricConfig)
    state = QuadState.at_rest(np.array([[0.0, 0.0, 1.0]]), yaw_rad=0.3)
    thrust, moment, R_d, w_d, _ = geometric_control(
        state,
        TrajectorySample.hold(state.position, 0.3),
        scaled_gains(config, nuswarm),
        nuswarm.mass,
        nuswarm.inertia,
        1.0,
    )
    np.testing.assert_allclose(thrust, nuswarm.mass * GRAVITY_M_S2)
    np.testing.assert_allclose(moment, 0.0, atol=1e-15)
    np.testing.assert_allclose(R_d, quat_to_rotation(state.quaternion), atol=1e-12)
    np.testing.assert_allclose(w_d, 0.0)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_geometric_moment_restores_an_attitude_error(nuswarm, axis):
    config = GeometricConfig()
    angles = np.zeros(3)
    angles[axis] = 0.1
    quaternion = quat_from_euler(*angles[:, None])
    state = QuadState(np.zeros((1, 3)), np.zeros((1, 3)), quaternion, np.zeros((1, 3)), np.zeros((1, 4)))
    _, moment, *_ = geometric_control(
        state,
        TrajectorySample.hold(np.zeros((1, 3))),
        scaled_gains(config, nuswarm),
        nuswarm.mass,
        nuswarm.inertia,
        1.0,
    )
    assert moment[0, axis] < 0  # pushes the body back toward level, yaw 0
    command = make_controller("geometric", nuswarm).compute(state, TrajectorySample.hold(np.zeros((1, 3))), 0.002)
    assert command.torque is not None and command.torque.shape == (1, 3)


def test_bounded_correction_is_bounded_and_restoring():
    config = load_controller_config("bounded")
    assert isinstance(config, BoundedConfig)
    huge = QuadState.at_rest(np.array([[100.0, -100.0, 50.0], [0.01, 0.0, 0.0]]))
    reference = TrajectorySample.hold(np.zeros((2, 3)))
    acceleration = bounded_acceleration(huge, reference, config)
    bound = config.outer_bound_m_s2 + config.inner_bound_m_s2
    assert np.all(np.abs(acceleration) <= bound)
    assert acceleration[0, 0] < 0 < acceleration[0, 1] and acceleration[0, 2] < 0
    # Small errors: a PD with k_p = L1 K1.
    k_p = config.outer_bound_m_s2 * config.position_gain_1_m
    assert acceleration[1, 0] == pytest.approx(-k_p * 0.01, rel=1e-3)


@pytest.mark.parametrize("name", ["rpt", "pd", "geometric", "bounded"])
def test_every_controller_accepts_a_shared_single_agent_reference(name):
    params = VehicleParams.repeat(load_vehicle("nuswarm"), 3)
    controller = make_controller(name, params)
    state = QuadState.at_rest(np.array([[0, 0, 1.0], [1, 0, 1.0], [2, 0, 1.0]]))
    reference = Circle(radius_m=1.0, speed_m_s=1.0).sample(1.0)  # shapes (3,) and ()
    command = controller.compute(state, reference, 0.02)
    assert command.thrust.shape == (3,) and command.quaternion.shape == (3, 4) and command.body_rates.shape == (3, 3)
    np.testing.assert_allclose(np.linalg.norm(command.quaternion, axis=1), 1.0)
    assert np.all(command.thrust >= 0) and np.all(command.thrust <= params.max_thrust)
