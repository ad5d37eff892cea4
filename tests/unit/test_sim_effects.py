"""Each optional effect (DESIGN §7) changes the simulated dynamics as its formula says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.geometry import quat_normalize, quat_to_rotation
from gcs.sim_agents import EffectParams, Simulator
from gcs.sim_agents.drag import rotor_drag_acceleration
from gcs.sim_agents.effects import GROUND_EFFECT_MAX_FACTOR, downwash_acceleration, ground_effect_factor
from gcs.types import GRAVITY_M_S2, AttitudeTarget, QuadState
from gcs.vehicle import EffectsConfig, load_vehicle

pytestmark = pytest.mark.unit

NUSWARM = load_vehicle("nuswarm")
HOVER = NUSWARM.hover_rotor_speed_rad_s


def with_effects(**effects) -> object:
    return NUSWARM.with_effects(EffectsConfig.model_validate(effects))


def state_at(position, velocity=None, rotor_speed: float = HOVER) -> QuadState:
    position = np.atleast_2d(np.asarray(position, dtype=float))
    n = position.shape[0]
    rest = QuadState.at_rest(position)
    velocity = np.zeros((n, 3)) if velocity is None else np.atleast_2d(np.asarray(velocity, dtype=float))
    return QuadState(rest.position, velocity, rest.quaternion, rest.body_rates, np.full((n, 4), rotor_speed))


def one_step_acceleration(vehicle, start: QuadState, rate_hz: float = 1000.0, apply_effects: bool = True) -> np.ndarray:
    """World acceleration [m/s^2] (N, 3) over one physics step with the rotors held at their speeds."""
    configs = [vehicle] * start.count if not isinstance(vehicle, list) else vehicle
    sim = Simulator(configs, initial_state=start, rate_hz=rate_hz, apply_effects=apply_effects)
    after = sim.step_rotor_speeds(start.rotor_speeds.copy())
    return (after.velocity - start.velocity) / sim.dt


def test_nominal_configs_have_no_effects():
    for name in ("nuswarm", "crazyflie2", "iris"):
        assert load_vehicle(name).effects.active() == []
    neutral = EffectParams.neutral(3)
    assert not (neutral.has_wind or neutral.has_drag or neutral.has_downwash or neutral.has_thrust_factor)


def test_thrust_scale_scales_the_applied_thrust():
    a = one_step_acceleration(with_effects(thrust_scale={"k": 0.8}), state_at([0, 0, 10]))
    assert a[0, 2] == pytest.approx((0.8 - 1.0) * GRAVITY_M_S2, rel=1e-9)


def test_apply_effects_false_gives_the_nominal_model():
    a = one_step_acceleration(with_effects(thrust_scale={"k": 0.8}), state_at([0, 0, 10]), apply_effects=False)
    assert abs(a[0, 2]) < 1e-9


def test_ground_effect_factor_at_known_heights():
    r = np.array([0.04, 0.04, 0.04, 0.0])
    z = np.array([0.02, 0.04, 1e-4, 0.01])
    factor = ground_effect_factor(z, r)
    # r / (4 z) = 1/2 -> 4/3; r / (4 z) = 1/4 -> 16/15; near z = 0 the clamp; r = 0 -> off.
    np.testing.assert_allclose(factor, [4 / 3, 16 / 15, GROUND_EFFECT_MAX_FACTOR, 1.0], rtol=1e-12)


def test_ground_effect_lifts_a_vehicle_near_the_ground():
    r = 0.04
    vehicle = with_effects(ground_effect={"rotor_radius": r})
    a = one_step_acceleration(vehicle, state_at([[0, 0, r / 2], [1, 0, 10.0]]))
    assert a[0, 2] == pytest.approx((4 / 3 - 1) * GRAVITY_M_S2, rel=1e-6)
    assert abs(a[1, 2]) < 1e-3  # 10 m up the factor is 1 + 1e-6


def test_battery_sag_reduces_thrust_with_time():
    rate = 0.01
    sim = Simulator(with_effects(battery_sag={"rate": rate}), initial_state=state_at([0, 0, 100]), rate_hz=1000.0)
    sim.step_rotor_speeds(np.full((1, 4), HOVER), steps=2000)  # 2 s
    v0 = sim.state.velocity[0, 2]
    t = sim.time_s
    a = (sim.step_rotor_speeds(np.full((1, 4), HOVER)).velocity[0, 2] - v0) / sim.dt
    # Thrust (1 - rate t) m g at hover speed, less the small inflow loss of the descent speed v0 < 0.
    inflow = 1 - abs(v0) / NUSWARM.rotor.zero_thrust_airspeed_m_s
    assert a == pytest.approx((1 - rate * t) * inflow * GRAVITY_M_S2 - GRAVITY_M_S2, rel=1e-6)
    assert a < -0.019 * GRAVITY_M_S2


def test_wind_acceleration_acts_directly():
    a = one_step_acceleration(with_effects(wind={"ax": 0.4, "ay": -0.2, "az": 0.1}), state_at([0, 0, 10]))
    np.testing.assert_allclose(a[0], [0.4, -0.2, 0.1], atol=1e-9)


def test_wind_velocity_pushes_through_rotor_drag():
    wind = (3.0, -1.0, 0.0)
    a = one_step_acceleration(with_effects(wind={"velocity_m_s": wind}), state_at([0, 0, 10]))
    # Relative air V_rw = 0 - wind: drag -k_drag w V_perp per rotor pushes the vehicle downwind.
    expected = 4 * NUSWARM.rotor.rotor_drag_coefficient * HOVER * np.array(wind[:2]) / NUSWARM.mass_kg
    np.testing.assert_allclose(a[0, :2], expected, rtol=1e-9)


def test_linear_body_drag_is_minus_r_d_rt_v():
    velocity = [[2.0, 1.0, -0.5]]
    yaw = math.pi / 2  # body x points along world y: world vx is body -y
    start = state_at([0, 0, 10], velocity)
    start = QuadState(
        start.position,
        start.velocity,
        np.array([[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]]),
        start.body_rates,
        start.rotor_speeds,
    )
    d = {"dx": 0.5, "dy": 0.2, "dz": 0.1}
    with_drag = one_step_acceleration(with_effects(rotor_drag=d), start)
    without = one_step_acceleration(NUSWARM, start)
    # World x is body -y (dy), world y is body x (dx), z is z (dz).
    np.testing.assert_allclose(with_drag[0] - without[0], [-0.2 * 2.0, -0.5 * 1.0, -0.1 * -0.5], rtol=1e-9)


def test_quadratic_drag_is_minus_c_speed_v():
    velocity = np.array([[3.0, -4.0, 0.0]])
    start = state_at([0, 0, 10], velocity)
    with_drag = one_step_acceleration(with_effects(quadratic_drag={"c": 0.02}), start)
    without = one_step_acceleration(NUSWARM, start)
    np.testing.assert_allclose(with_drag[0] - without[0], -0.02 * 5.0 * velocity[0], rtol=1e-9)


def test_downwash_pushes_the_lower_agent_only():
    params = {"peak_acceleration_m_s2": 3.0, "width_m": 0.3, "decay_length_m": 0.5}
    vehicle = with_effects(downwash=params)
    positions = [[0.0, 0.0, 1.0], [0.1, 0.0, 1.5], [10.0, 0.0, 1.0]]
    a = one_step_acceleration(vehicle, state_at(positions))
    expected_lower = -3.0 * math.exp(-((0.1 / 0.3) ** 2)) * math.exp(-0.5 / 0.5)
    assert a[0, 2] == pytest.approx(expected_lower, rel=1e-6)
    assert abs(a[1, 2]) < 1e-9  # the upper agent feels nothing
    assert abs(a[2, 2]) < 1e-9  # far away
    effects = EffectParams.from_effects([vehicle.effects, NUSWARM.effects])
    # Agent 1 has the effect off: it is not pushed even when below.
    pushed = downwash_acceleration(np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0]]), effects)
    assert pushed[0] == 0.0 and pushed[1] == 0.0


def _hover_then_thrust_step(vehicle, steps_before: int, steps_after: int) -> np.ndarray:
    sim = Simulator(vehicle, initial_state=state_at([0, 0, 10]))
    weight = NUSWARM.mass_kg * GRAVITY_M_S2
    level = np.array([[1.0, 0.0, 0.0, 0.0]])

    def command(thrust: float) -> AttitudeTarget:
        return AttitudeTarget(np.array([thrust]), level, np.zeros((1, 3)), np.zeros((1, 3)))

    heights = [sim.step(command(weight)).position[0, 2] for _ in range(steps_before)]
    heights += [sim.step(command(1.5 * weight)).position[0, 2] for _ in range(steps_after)]
    return np.array(heights)


def test_latency_shifts_the_response_by_the_delay():
    delay_steps = 15  # 30 ms at 500 Hz
    nominal = _hover_then_thrust_step(NUSWARM, 50, 200)
    delayed = _hover_then_thrust_step(with_effects(latency={"delay": delay_steps / 500.0}), 50, 200)
    np.testing.assert_allclose(delayed[delay_steps:], nominal[:-delay_steps], atol=1e-9)
    assert np.abs(delayed - nominal).max() > 1e-3


def test_motor_lag_filters_the_collective_thrust():
    tau = 0.2
    nominal = _hover_then_thrust_step(NUSWARM, 1, 200)
    lagged = _hover_then_thrust_step(with_effects(motor_lag={"tau": tau}), 1, 200)
    dt = 1 / 500.0
    k = round(tau / dt)  # acceleration sampled at t = tau after the step
    accel_nominal = (nominal[k + 2] - 2 * nominal[k + 1] + nominal[k]) / dt**2
    accel_lagged = (lagged[k + 2] - 2 * lagged[k + 1] + lagged[k]) / dt**2
    # First-order lag: 63 % of the thrust change after tau (the rotor lag of 12-25 ms comes on top).
    assert accel_lagged / accel_nominal == pytest.approx(1 - math.exp(-1), abs=0.05)


def test_each_agent_has_its_own_effects():
    configs = [NUSWARM, with_effects(thrust_scale={"k": 1.1}), with_effects(wind={"az": -1.0})]
    a = one_step_acceleration(configs, state_at([[0, 0, 10], [2, 0, 10], [4, 0, 10]]))
    np.testing.assert_allclose(a[:, 2], [0.0, 0.1 * GRAVITY_M_S2, -1.0], atol=1e-9)


def test_delay_line_delays_each_agent_by_its_own_steps():
    from gcs.sim_agents.latency import DelayLine

    line = DelayLine(np.array([0.0, 0.004, 0.01]), dt=0.002, width=1)
    outputs = [line.push(np.full((3, 1), float(k)))[:, 0] for k in range(8)]
    # Delays of 0, 2 and 5 steps; before the history fills, the first command is repeated.
    np.testing.assert_array_equal(outputs[7], [7.0, 5.0, 2.0])
    np.testing.assert_array_equal(outputs[1], [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="latency"):
        DelayLine(np.array([-1.0]), dt=0.002, width=1)


def test_one_drag_model_for_three_axes_and_for_the_rotor_plane():
    """-R D R^T v with D = diag(d_x, d_y, d_z), and (d_x, d_y) meaning d_z = 0 (RPT, the feed-forward, the gap tool)."""
    rng = np.random.default_rng(5)
    rotation = quat_to_rotation(quat_normalize(rng.normal(size=(4, 4))))
    velocity, drag = rng.normal(size=(4, 3)), rng.uniform(0.1, 0.6, (4, 3))
    explicit = np.stack([-r @ np.diag(d) @ r.T @ v for r, d, v in zip(rotation, drag, velocity, strict=True)])
    np.testing.assert_allclose(rotor_drag_acceleration(rotation, drag, velocity), explicit, atol=1e-12)
    in_plane = drag * [1.0, 1.0, 0.0]
    explicit = np.stack([-r @ np.diag(d) @ r.T @ v for r, d, v in zip(rotation, in_plane, velocity, strict=True)])
    np.testing.assert_allclose(rotor_drag_acceleration(rotation, drag[:, :2], velocity), explicit, atol=1e-12)
