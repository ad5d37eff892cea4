"""PX4-like inner loop: attitude and thrust tracking, limits, mixer desaturation, torque pass-through."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.geometry import euler_from_quat, quat_from_euler, quat_from_yaw
from gcs.sim_agents import InnerLoopParams, Simulator
from gcs.sim_agents.inner_loop import attitude_rate_setpoint, limit_tilt
from gcs.sim_agents.mixer import MixerParams, mix
from gcs.types import GRAVITY_M_S2, AttitudeTarget, QuadState
from gcs.vehicle import VehicleParams, load_vehicle

pytestmark = pytest.mark.unit

NUSWARM = load_vehicle("nuswarm")
CRAZYFLIE = load_vehicle("crazyflie2")
IRIS = load_vehicle("iris")


def without_rotor_aero(vehicle):
    """The vehicle with rotor drag, rolling moment and inflow thrust loss off, to look at the inner loop alone."""
    rotor = vehicle.rotor.model_copy(
        update={"rotor_drag_coefficient": 0.0, "rolling_moment_coefficient": 0.0, "zero_thrust_airspeed_m_s": 1e12}
    )
    return vehicle.model_copy(update={"rotor": rotor})


def hovering(vehicle, n: int = 1, height_m: float = 20.0) -> QuadState:
    position = np.zeros((n, 3))
    position[:, 0] = np.arange(n)
    position[:, 2] = height_m
    rest = QuadState.at_rest(position)
    speeds = np.full((n, 4), vehicle.hover_rotor_speed_rad_s)
    return QuadState(rest.position, rest.velocity, rest.quaternion, rest.body_rates, speeds)


def target(thrust, quaternion, rates=None, torque=None) -> AttitudeTarget:
    quaternion = np.atleast_2d(quaternion)
    n = quaternion.shape[0]
    return AttitudeTarget(
        thrust=np.broadcast_to(np.asarray(thrust, dtype=float), (n,)).copy(),
        quaternion=quaternion,
        body_rates=np.zeros((n, 3)) if rates is None else rates,
        acceleration=np.zeros((n, 3)),
        torque=torque,
    )


@pytest.mark.parametrize("vehicle", [NUSWARM, CRAZYFLIE, IRIS], ids=lambda v: v.name)
def test_tracks_an_attitude_step(vehicle):
    vehicle = without_rotor_aero(vehicle)
    sim = Simulator(vehicle, initial_state=hovering(vehicle))
    roll, pitch, yaw = math.radians(20.0), math.radians(-10.0), math.radians(30.0)
    weight = vehicle.mass_kg * GRAVITY_M_S2
    command = target(weight, quat_from_euler(np.array([roll]), np.array([pitch]), np.array([yaw])))
    state = sim.step(command, steps=500)  # 1 s
    np.testing.assert_allclose(euler_from_quat(state.quaternion)[0], [roll, pitch, yaw], atol=math.radians(1.0))
    np.testing.assert_allclose(state.body_rates[0], 0.0, atol=0.05)


def test_settles_an_attitude_step_with_full_rotor_aerodynamics():
    sim = Simulator(NUSWARM, initial_state=hovering(NUSWARM))
    roll = math.radians(15.0)
    command = target(
        NUSWARM.mass_kg * GRAVITY_M_S2, quat_from_euler(np.array([roll]), np.array([0.0]), np.array([0.0]))
    )
    state = sim.step(command, steps=150)  # 0.3 s, before the sideways speed grows large
    assert euler_from_quat(state.quaternion)[0, 0] == pytest.approx(roll, abs=math.radians(2.0))


def test_tilt_settles_before_yaw():
    sim = Simulator(NUSWARM, initial_state=hovering(NUSWARM))
    command = target(NUSWARM.mass_kg * GRAVITY_M_S2, quat_from_euler(np.array([0.3]), np.array([0.0]), np.array([1.5])))
    state = sim.step(command, steps=50)  # 0.1 s
    roll, _, yaw = euler_from_quat(state.quaternion)[0]
    assert roll / 0.3 > yaw / 1.5  # the larger part of the tilt error is gone first


def test_small_errors_see_the_configured_gains():
    gains = InnerLoopParams.from_configs([NUSWARM])
    p_roll, _, p_yaw = NUSWARM.inner_loop.attitude_p
    level = np.array([[1.0, 0.0, 0.0, 0.0]])
    small = 1e-4
    yaw_rates = attitude_rate_setpoint(level, quat_from_yaw(np.array([small])), gains.error_gain, gains.yaw_weight)
    roll_rates = attitude_rate_setpoint(
        level, quat_from_euler(np.array([small]), np.array([0.0]), np.array([0.0])), gains.error_gain, gains.yaw_weight
    )
    np.testing.assert_allclose(yaw_rates[0], [0, 0, p_yaw * small], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(roll_rates[0], [p_roll * small, 0, 0], rtol=1e-6, atol=1e-12)


def test_tracks_a_thrust_command():
    sim = Simulator(NUSWARM, initial_state=hovering(NUSWARM))
    thrust = 1.3 * NUSWARM.mass_kg * GRAVITY_M_S2
    state = sim.step(target(thrust, [1.0, 0, 0, 0]), steps=100)
    np.testing.assert_allclose(state.rotor_speeds, math.sqrt(thrust / (4 * NUSWARM.rotor.motor_constant)), rtol=1e-4)
    v0 = state.velocity[0, 2]
    state = sim.step(target(thrust, [1.0, 0, 0, 0]), steps=10)
    acceleration = (state.velocity[0, 2] - v0) / (10 * sim.dt)
    # Minus the small axial-inflow thrust loss of the plugin model at this climb speed.
    inflow = 1 - state.velocity[0, 2] / NUSWARM.rotor.zero_thrust_airspeed_m_s
    assert acceleration == pytest.approx(thrust * inflow / NUSWARM.mass_kg - GRAVITY_M_S2, rel=2e-2)


def test_collective_thrust_is_clipped_to_its_range():
    sim = Simulator(NUSWARM, count=2, initial_state=hovering(NUSWARM, 2))
    max_thrust = NUSWARM.max_thrust_n
    state = sim.step(target([10 * max_thrust, 0.0], np.tile([1.0, 0, 0, 0], (2, 1))), steps=200)
    thrust = NUSWARM.rotor.motor_constant * np.sum(state.rotor_speeds**2, axis=1)
    assert thrust[0] == pytest.approx(max_thrust, rel=1e-6)
    assert thrust[1] == pytest.approx(NUSWARM.inner_loop.min_thrust_fraction * max_thrust, rel=1e-3)


def test_tilt_is_limited():
    max_tilt = NUSWARM.inner_loop.max_tilt_rad
    steep = quat_from_euler(np.array([1.45]), np.array([0.0]), np.array([0.7]))
    limited = limit_tilt(steep, np.array([max_tilt]))
    z_axis_up = 1 - 2 * (limited[0, 1] ** 2 + limited[0, 2] ** 2)
    assert math.acos(z_axis_up) == pytest.approx(max_tilt, abs=1e-9)
    assert euler_from_quat(limited)[0, 2] == pytest.approx(0.7, abs=1e-9)
    mild = quat_from_euler(np.array([0.2]), np.array([0.1]), np.array([0.3]))
    np.testing.assert_array_equal(limit_tilt(mild, np.array([max_tilt])), mild)

    vehicle = without_rotor_aero(NUSWARM)
    sim = Simulator(vehicle, initial_state=hovering(vehicle, height_m=100.0))
    state = sim.step(target(vehicle.max_thrust_n, steep), steps=300)
    tilt = math.acos(1 - 2 * (state.quaternion[0, 1] ** 2 + state.quaternion[0, 2] ** 2))
    assert tilt == pytest.approx(max_tilt, abs=math.radians(1.0))


def test_mixer_gives_up_yaw_before_roll_and_keeps_thrust():
    params = VehicleParams.repeat(NUSWARM, 1)
    weight = NUSWARM.mass_kg * GRAVITY_M_S2
    # Roll torque the rotors can serve at this thrust, plus far more yaw torque than they can.
    roll, yaw = 0.05, 0.05
    result = mix(np.array([weight]), np.array([[roll, 0.0, yaw]]), MixerParams.from_params(params))
    achieved = params.allocation[0] @ result.rotor_thrusts[0]
    assert achieved[0] == pytest.approx(weight, rel=1e-9)
    assert achieved[1] == pytest.approx(roll, rel=1e-9)
    assert achieved[2] == pytest.approx(0.0, abs=1e-12)
    assert 0.0 < achieved[3] < yaw
    assert result.saturated_positive[0, 2] and not result.saturated_positive[0, 0]
    high = NUSWARM.rotor.motor_constant * NUSWARM.rotor.max_rot_velocity_rad_s**2
    assert np.all(result.rotor_thrusts <= high) and np.all(result.rotor_thrusts >= 0.0)


def test_mixer_reduces_thrust_rather_than_roll_at_full_throttle():
    params = VehicleParams.repeat(NUSWARM, 1)
    result = mix(np.array([NUSWARM.max_thrust_n]), np.array([[0.03, 0.0, 0.0]]), MixerParams.from_params(params))
    achieved = params.allocation[0] @ result.rotor_thrusts[0]
    assert achieved[1] == pytest.approx(0.03, rel=1e-9)
    assert achieved[0] < NUSWARM.max_thrust_n


def test_unsaturated_mix_is_the_allocation_inverse(rng):
    params = VehicleParams.from_configs([NUSWARM, CRAZYFLIE, IRIS])
    weights = np.array([c.mass_kg * GRAVITY_M_S2 for c in (NUSWARM, CRAZYFLIE, IRIS)])
    torque = rng.normal(size=(3, 3)) * 1e-4
    result = mix(weights, torque, MixerParams.from_params(params))
    wrench = np.einsum("nij,nj->ni", params.allocation, result.rotor_thrusts)
    np.testing.assert_allclose(wrench[:, 0], weights, rtol=1e-12)
    np.testing.assert_allclose(wrench[:, 1:], torque, rtol=1e-9, atol=1e-15)
    assert not result.saturated_positive.any() and not result.saturated_negative.any()


def test_torque_command_is_applied_directly():
    vehicle = without_rotor_aero(NUSWARM)
    sim = Simulator(vehicle, initial_state=hovering(vehicle), rate_hz=1000.0)
    torque = np.array([[1e-3, -2e-3, 5e-4]])
    command = target(vehicle.mass_kg * GRAVITY_M_S2, [1.0, 0, 0, 0], torque=torque)
    state = sim.step(command, steps=300)  # the motors settle on the mixer output (12 spin-down time constants)
    # Then the body spins up at J^-1 (torque - Omega x J Omega).
    inertia = np.asarray(vehicle.inertia_kg_m2)
    rates = state.body_rates[0].copy()
    after = sim.step(command).body_rates[0]
    expected = (torque[0] - np.cross(rates, inertia * rates)) / inertia
    np.testing.assert_allclose((after - rates) / sim.dt, expected, rtol=1e-3)


def test_acceleration_setpoint_is_flown():
    vehicle = without_rotor_aero(NUSWARM)
    sim = Simulator(vehicle, initial_state=hovering(vehicle, height_m=50.0))
    acceleration = np.array([[1.0, -0.5, 0.3]])
    sim.step_acceleration(acceleration, np.array([0.4]), steps=250)
    v0 = sim.state.velocity.copy()
    state = sim.step_acceleration(acceleration, np.array([0.4]), steps=250)
    measured = (state.velocity - v0) / (250 * sim.dt)
    np.testing.assert_allclose(measured[0], acceleration[0], atol=0.02)
    assert euler_from_quat(state.quaternion)[0, 2] == pytest.approx(0.4, abs=0.02)


def test_hover_command_keeps_the_current_yaw():
    state = hovering(NUSWARM)
    yawed = QuadState(
        state.position, state.velocity, quat_from_yaw(np.array([1.2])), state.body_rates, state.rotor_speeds
    )
    sim = Simulator(NUSWARM, initial_state=yawed)
    command = sim.hover_command()
    assert command.thrust[0] == pytest.approx(NUSWARM.mass_kg * GRAVITY_M_S2)
    np.testing.assert_allclose(command.quaternion, quat_from_yaw(np.array([1.2])), atol=1e-12)
    out = sim.step(command, steps=500)
    assert abs(out.position[0, 2] - 20.0) < 1e-3
    assert euler_from_quat(out.quaternion)[0, 2] == pytest.approx(1.2, abs=1e-6)


def test_rate_integral_stays_reset_while_landed():
    sim = Simulator(NUSWARM)
    tilted = quat_from_euler(np.array([0.5]), np.array([0.0]), np.array([0.0]))
    sim.step(target(0.5 * NUSWARM.mass_kg * GRAVITY_M_S2, tilted), steps=500)
    assert sim.landed[0]
    np.testing.assert_array_equal(sim._loop.rate_integral, 0.0)
