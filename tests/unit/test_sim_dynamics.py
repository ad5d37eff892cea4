"""Physics of the vectorized simulator: rigid body, mixers, motors, rotor drag, ground, vectorization."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.sim_agents import EffectParams, PhysicsContext, ProcessNoise, Simulator, physics_step
from gcs.sim_agents.aerodynamics import RotorConstants, rotor_wrench
from gcs.types import GRAVITY_M_S2, QuadState
from gcs.vehicle import EffectsConfig, VehicleParams, load_vehicle

pytestmark = pytest.mark.unit

NUSWARM = load_vehicle("nuswarm")  # plus layout
CRAZYFLIE = load_vehicle("crazyflie2")  # x layout
IRIS = load_vehicle("iris")  # custom layout


def airborne(n: int = 1, height_m: float = 10.0, rotor_speed: float = 0.0) -> QuadState:
    position = np.zeros((n, 3))
    position[:, 0] = np.arange(n)
    position[:, 2] = height_m
    state = QuadState.at_rest(position)
    return QuadState(
        position=state.position,
        velocity=state.velocity,
        quaternion=state.quaternion,
        body_rates=state.body_rates,
        rotor_speeds=np.full((n, 4), rotor_speed),
    )


def test_hover_rotor_speed_is_sqrt_mg_over_4kt():
    expected = math.sqrt(NUSWARM.mass_kg * GRAVITY_M_S2 / (4 * NUSWARM.rotor.motor_constant))
    sim = Simulator(NUSWARM, initial_state=airborne(rotor_speed=expected))
    state = sim.step(sim.hover_command(), steps=500)
    np.testing.assert_allclose(state.rotor_speeds, expected, rtol=1e-9)
    np.testing.assert_allclose(state.position[0, 2], 10.0, atol=1e-6)


@pytest.mark.parametrize("vehicle", [NUSWARM, CRAZYFLIE, IRIS], ids=lambda v: v.name)
def test_exact_hover_speeds_hold_altitude(vehicle):
    hover = vehicle.hover_rotor_speed_rad_s
    sim = Simulator(vehicle, initial_state=airborne(rotor_speed=hover))
    state = sim.step_rotor_speeds(np.full((1, 4), hover), steps=1000)  # 2 s at 500 Hz
    assert abs(state.position[0, 2] - 10.0) < 1e-3
    np.testing.assert_allclose(state.position[0, :2], 0.0, atol=1e-9)
    # Only round-off torques (rotor positions from cos/sin) are left to tilt it.
    np.testing.assert_allclose(state.quaternion[0], [1, 0, 0, 0], atol=1e-7)


def test_free_fall_matches_gravity():
    sim = Simulator(NUSWARM, initial_state=airborne(height_m=100.0))
    steps = 500
    state = sim.step_rotor_speeds(np.zeros((1, 4)), steps=steps)
    t = steps * sim.dt
    assert state.velocity[0, 2] == pytest.approx(-GRAVITY_M_S2 * t, rel=1e-12)
    np.testing.assert_allclose(state.velocity[0, :2], 0.0, atol=1e-15)
    # Semi-implicit Euler: z = z0 - g dt^2 n (n + 1) / 2, i.e. 1/2 g t^2 plus g t dt / 2.
    assert state.position[0, 2] == pytest.approx(100.0 - GRAVITY_M_S2 * sim.dt**2 * steps * (steps + 1) / 2, rel=1e-12)
    assert abs(state.position[0, 2] - (100.0 - 0.5 * GRAVITY_M_S2 * t * t)) <= GRAVITY_M_S2 * t * sim.dt


def _rates_after_boost(vehicle, rotor_index: int, boost: float = 1.05) -> np.ndarray:
    """Body rates one step after speeding up one rotor from hover (angular acceleration x dt)."""
    speeds = np.full((1, 4), vehicle.hover_rotor_speed_rad_s)
    speeds[0, rotor_index] *= boost
    start = airborne(rotor_speed=0.0)
    start = QuadState(start.position, start.velocity, start.quaternion, start.body_rates, speeds)
    context = PhysicsContext.build(VehicleParams.repeat(vehicle, 1), EffectParams.neutral(1), dt=1e-3)
    return physics_step(start, speeds, context).state.body_rates[0]


def test_plus_mixer_torque_signs():
    # Plus layout (Gestelt eq. 10): 1 front, 2 left, 3 back, 4 right. Positive roll = left side up.
    front, left, back, right = (_rates_after_boost(NUSWARM, i) for i in range(4))
    assert left[0] > 0 and right[0] < 0  # roll
    assert front[1] < 0 and back[1] > 0  # nose up is negative pitch about FLU y
    for rates in (front, back):
        assert abs(rates[0]) < 1e-9 * abs(rates[1])
    for rates in (left, right):
        assert abs(rates[1]) < 1e-9 * abs(rates[0])


def test_x_mixer_torque_signs():
    # X layout: 1 front-left, 2 back-left, 3 back-right, 4 front-right.
    front_left, back_left, back_right, front_right = (_rates_after_boost(CRAZYFLIE, i) for i in range(4))
    assert front_left[0] > 0 and front_left[1] < 0
    assert back_left[0] > 0 and back_left[1] > 0
    assert back_right[0] < 0 and back_right[1] > 0
    assert front_right[0] < 0 and front_right[1] < 0
    assert abs(front_left[0]) == pytest.approx(abs(front_left[1]), rel=1e-3)  # L / sqrt(2) on both rows


def test_yaw_reaction_torque_sign_and_magnitude():
    # Rotors 1 and 3 of the plus layout have direction +1: speeding both up yaws the body +z only.
    hover = NUSWARM.hover_rotor_speed_rad_s
    boosted = 1.05 * hover
    state = airborne(rotor_speed=hover)
    state = QuadState(
        position=state.position,
        velocity=state.velocity,
        quaternion=state.quaternion,
        body_rates=state.body_rates,
        rotor_speeds=np.array([[boosted, hover, boosted, hover]]),
    )
    params = VehicleParams.repeat(NUSWARM, 1)
    context = PhysicsContext.build(params, EffectParams.neutral(1), dt=1e-3)
    rates = physics_step(state, state.rotor_speeds, context).state.body_rates[0]
    k_t, k_m = NUSWARM.rotor.motor_constant, NUSWARM.rotor.moment_constant_m
    expected_yaw_acceleration = k_m * k_t * 2 * (boosted**2 - hover**2) / NUSWARM.inertia_kg_m2[2]
    assert rates[2] == pytest.approx(expected_yaw_acceleration * 1e-3, rel=1e-12)
    assert rates[2] > 0
    np.testing.assert_allclose(rates[:2], 0.0, atol=1e-12)


def test_rotor_drag_opposes_velocity_with_the_gazebo_magnitude():
    params = VehicleParams.repeat(NUSWARM, 1)
    w = NUSWARM.hover_rotor_speed_rad_s
    velocity = np.array([[2.0, -1.0, 0.0]])
    wrench = rotor_wrench(velocity, np.zeros((1, 3)), np.full((1, 4), w), rotor=RotorConstants.from_params(params))
    k_drag, k_roll = NUSWARM.rotor.rotor_drag_coefficient, NUSWARM.rotor.rolling_moment_coefficient
    np.testing.assert_allclose(wrench.force[0, :2], -4 * k_drag * w * velocity[0, :2], rtol=1e-12)
    assert wrench.force[0, 2] == pytest.approx(4 * NUSWARM.rotor.motor_constant * w * w, rel=1e-12)
    np.testing.assert_allclose(wrench.torque[0, :2], -4 * k_roll * w * velocity[0, :2], rtol=1e-12)
    assert abs(wrench.torque[0, 2]) < 1e-15


def test_axial_inflow_reduces_thrust_linearly_to_zero_at_alpha():
    params = VehicleParams.repeat(NUSWARM, 3)
    w = np.full((3, 4), 1000.0)
    alpha = NUSWARM.rotor.zero_thrust_airspeed_m_s
    velocity = np.array([[0.0, 0.0, -0.2 * alpha], [0.0, 0.0, 0.5 * alpha], [0.0, 0.0, -1.5 * alpha]])
    wrench = rotor_wrench(velocity, np.zeros((3, 3)), w, rotor=RotorConstants.from_params(params))
    static = 4 * NUSWARM.rotor.motor_constant * 1000.0**2
    np.testing.assert_allclose(wrench.force[:, 2], [0.8 * static, 0.5 * static, 0.0], rtol=1e-12)


def test_yaw_spin_drags_each_rotor_through_omega_cross_r():
    params = VehicleParams.repeat(NUSWARM, 1)
    w, yaw_rate, arm = 1000.0, 3.0, NUSWARM.layout.arm_length_m
    wrench = rotor_wrench(
        np.zeros((1, 3)), np.array([[0.0, 0.0, yaw_rate]]), np.full((1, 4), w), rotor=RotorConstants.from_params(params)
    )
    np.testing.assert_allclose(wrench.force[0, :2], 0.0, atol=1e-15)  # tangential drags cancel
    k_drag = NUSWARM.rotor.rotor_drag_coefficient
    assert wrench.torque[0, 2] == pytest.approx(-4 * k_drag * w * arm * arm * yaw_rate, rel=1e-9)


def test_rotor_drag_decelerates_a_gliding_vehicle():
    hover = NUSWARM.hover_rotor_speed_rad_s
    start = airborne(rotor_speed=hover)
    start = QuadState(
        start.position, np.array([[3.0, 0.0, 0.0]]), start.quaternion, start.body_rates, start.rotor_speeds
    )
    sim = Simulator(NUSWARM, initial_state=start, rate_hz=1000.0)
    state = sim.step_rotor_speeds(np.full((1, 4), hover), steps=1)
    expected = -4 * NUSWARM.rotor.rotor_drag_coefficient * hover * 3.0 / NUSWARM.mass_kg
    assert (state.velocity[0, 0] - 3.0) / sim.dt == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize(("start", "target", "tau_name"), [(0.0, 1000.0, "up"), (1000.0, 0.0, "down")])
def test_motor_step_response_reaches_63_percent_at_tau(start, target, tau_name):
    rate_hz = 4000.0
    sim = Simulator(NUSWARM, initial_state=airborne(height_m=1000.0, rotor_speed=start), rate_hz=rate_hz)
    tau = NUSWARM.rotor.time_constant_up_s if tau_name == "up" else NUSWARM.rotor.time_constant_down_s
    state = sim.step_rotor_speeds(np.full((1, 4), target), steps=round(tau * rate_hz))
    np.testing.assert_allclose(state.rotor_speeds, start + (1 - math.exp(-1)) * (target - start), rtol=1e-9)


def test_rotor_speeds_are_clipped_to_their_range():
    sim = Simulator(NUSWARM, initial_state=airborne(height_m=1000.0))
    state = sim.step_rotor_speeds(np.array([[1e6, -50.0, 1e6, -50.0]]), steps=200)
    np.testing.assert_allclose(state.rotor_speeds[0], [2700.0, 0.0, 2700.0, 0.0])


def _random_state(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return QuadState(
        position=rng.normal(size=(n, 3)) + np.array([0.0, 0.0, 3.0]),
        velocity=rng.normal(size=(n, 3)) * 3,
        quaternion=q,
        body_rates=rng.normal(size=(n, 3)),
        rotor_speeds=rng.uniform(300, 2000, size=(n, 4)),
    )


def _row(state: QuadState, i: int) -> QuadState:
    return QuadState(*(getattr(state, f)[i : i + 1] for f in QuadState.__dataclass_fields__))


def test_vectorized_step_equals_single_agent_steps(rng):
    effects = [
        EffectsConfig(),
        EffectsConfig.model_validate(
            {"wind": {"ax": 0.3, "velocity_m_s": (2.0, -1.0, 0.5)}, "thrust_scale": {"k": 0.9}}
        ),
        EffectsConfig.model_validate({"rotor_drag": {"dx": 0.3, "dy": 0.2}, "quadratic_drag": {"c": 0.05}}),
        EffectsConfig.model_validate({"ground_effect": {"rotor_radius": 0.05}, "battery_sag": {"rate": 0.01}}),
        EffectsConfig(),
    ]
    configs = [NUSWARM, CRAZYFLIE, IRIS, NUSWARM.with_effects(effects[3]), IRIS]
    configs = [c.with_effects(e) if i < 3 else c for i, (c, e) in enumerate(zip(configs, effects, strict=True))]
    n = len(configs)
    state = _random_state(rng, n)
    command = rng.uniform(0, 2500, size=(n, 4))
    whole = Simulator(configs, initial_state=state)
    whole.step_rotor_speeds(command, steps=3)
    for i in range(n):
        single = Simulator([configs[i]], initial_state=_row(state, i))
        single.step_rotor_speeds(command[i : i + 1], steps=3)
        for name in QuadState.__dataclass_fields__:
            np.testing.assert_allclose(
                getattr(whole.state, name)[i], getattr(single.state, name)[0], rtol=1e-12, atol=1e-12
            )


def test_rests_on_the_ground_without_sinking_or_sliding():
    sim = Simulator(NUSWARM, count=2)
    assert sim.landed.all()
    half = np.full((2, 4), NUSWARM.hover_rotor_speed_rad_s * math.sqrt(0.5))  # half the weight
    state = sim.step_rotor_speeds(half, steps=1000)
    np.testing.assert_array_equal(state.position, [[0, 0, 0], [1, 0, 0]])
    np.testing.assert_array_equal(state.velocity, 0.0)
    assert sim.landed.all()


def test_tilted_on_the_ground_with_thrust_does_not_slide():
    tilted = QuadState.at_rest(np.zeros((1, 3)))
    angle = math.radians(10.0)
    tilted = QuadState(
        tilted.position,
        tilted.velocity,
        np.array([[math.cos(angle / 2), math.sin(angle / 2), 0, 0]]),
        tilted.body_rates,
        tilted.rotor_speeds,
    )
    sim = Simulator(NUSWARM, initial_state=tilted)
    state = sim.step_rotor_speeds(np.full((1, 4), NUSWARM.hover_rotor_speed_rad_s * 0.8), steps=500)
    np.testing.assert_allclose(state.position, 0.0, atol=1e-12)
    assert sim.landed[0]


def test_drop_lands_without_bouncing():
    sim = Simulator(NUSWARM, initial_state=airborne(height_m=0.5))
    heights = []
    for _ in range(400):
        heights.append(sim.step_rotor_speeds(np.zeros((1, 4))).position[0, 2])
    touchdown = next(i for i, z in enumerate(heights) if z <= 0.0)
    assert touchdown < 400
    assert max(heights[touchdown:]) == 0.0
    assert min(heights) == 0.0
    assert sim.landed[0]
    np.testing.assert_array_equal(sim.state.velocity, 0.0)


def test_take_off_from_the_ground():
    sim = Simulator(NUSWARM)
    hover = sim.hover_command()
    climb = type(hover)(hover.thrust * 1.5, hover.quaternion, hover.body_rates, hover.acceleration)
    state = sim.step(climb, steps=500)
    assert not sim.landed[0]
    assert state.position[0, 2] > 1.0
    np.testing.assert_allclose(state.position[0, :2], 0.0, atol=1e-6)


def test_ground_height_is_configurable():
    sim = Simulator(NUSWARM, ground_z_m=2.5)
    state = sim.step_rotor_speeds(np.zeros((1, 4)), steps=100)
    assert state.position[0, 2] == 2.5
    assert sim.landed[0]


def test_process_noise_is_deterministic_for_a_seed():
    noise = ProcessNoise(acceleration_std_m_s2=0.5, angular_acceleration_std_rad_s2=2.0)
    runs = []
    for seed in (7, 7, 8):
        sim = Simulator(NUSWARM, count=3, seed=seed, initial_state=airborne(3, rotor_speed=1278.0), process_noise=noise)
        runs.append(sim.step(sim.hover_command(), steps=200))
    np.testing.assert_array_equal(runs[0].position, runs[1].position)
    np.testing.assert_array_equal(runs[0].quaternion, runs[1].quaternion)
    assert np.abs(runs[0].position - runs[2].position).max() > 1e-6


def test_quaternion_stays_normalised_while_tumbling():
    state = airborne(rotor_speed=0.0)
    state = QuadState(
        state.position, state.velocity, state.quaternion, np.array([[20.0, -13.0, 7.0]]), state.rotor_speeds
    )
    sim = Simulator(NUSWARM, initial_state=state)
    out = sim.step_rotor_speeds(np.zeros((1, 4)), steps=2000)
    assert np.linalg.norm(out.quaternion[0]) == pytest.approx(1.0, abs=1e-14)


def test_rejects_bad_shapes():
    sim = Simulator(NUSWARM, count=2)
    with pytest.raises(ValueError, match="rotor_speed_command"):
        sim.step_rotor_speeds(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="count"):
        Simulator([NUSWARM, IRIS], count=3)
    with pytest.raises(ValueError, match="position"):
        sim.reset(QuadState.at_rest(np.zeros((1, 3))))


def test_vectorized_inner_loop_and_physics_equal_single_agent_runs(rng):
    from gcs.geometry import quat_from_euler
    from gcs.types import AttitudeTarget

    configs = [
        NUSWARM,
        CRAZYFLIE,
        IRIS,
        NUSWARM.with_effects(EffectsConfig.model_validate({"latency": {"delay": 0.01}})),
    ]
    n = len(configs)
    state = _random_state(rng, n)
    weights = np.array([c.mass_kg * GRAVITY_M_S2 for c in configs])
    commands = [
        AttitudeTarget(
            thrust=weights * rng.uniform(0.5, 1.5, n),
            quaternion=quat_from_euler(rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-3, 3, n)),
            body_rates=rng.normal(size=(n, 3)),
            acceleration=np.zeros((n, 3)),
        )
        for _ in range(3)
    ]
    whole = Simulator(configs, initial_state=state)
    singles = [Simulator([configs[i]], initial_state=_row(state, i)) for i in range(n)]
    for command in commands:
        whole.step(command, steps=4)
        for i, single in enumerate(singles):
            single.step(
                AttitudeTarget(
                    *(getattr(command, f)[i : i + 1] for f in ("thrust", "quaternion", "body_rates", "acceleration"))
                ),
                steps=4,
            )
    for i, single in enumerate(singles):
        for name in QuadState.__dataclass_fields__:
            np.testing.assert_allclose(
                getattr(whole.state, name)[i], getattr(single.state, name)[0], rtol=1e-12, atol=1e-12
            )


def test_default_start_is_on_the_ground_one_metre_apart():
    sim = Simulator(NUSWARM, count=4)
    np.testing.assert_array_equal(sim.state.position, [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    np.testing.assert_array_equal(sim.state.rotor_speeds, 0.0)
    assert sim.landed.all() and sim.time_s == 0.0 and sim.dt == pytest.approx(1 / 500)
    sim.step_rotor_speeds(np.zeros((4, 4)), steps=5)
    assert sim.time_s == pytest.approx(5 / 500)
    sim.reset(airborne(4, rotor_speed=100.0))
    assert sim.time_s == 0.0 and not sim.landed.any()
