"""Rigid-body 6-DoF step of N quadrotors with motors, rotor aerodynamics, effects and ground contact.

Gestelt section III (DESIGN §2), world ENU, body FLU:
  dP/dt = V,  dV/dt = (1/m) R F_b - g e3 (+ effect accelerations),
  dq/dt = 1/2 q ⊗ (0, Omega),  dOmega/dt = J^-1 (M_b - Omega x J Omega).
Integration is semi-implicit (symplectic) Euler: velocities first from the forces at the start
of the step, then positions with the new velocities, and the attitude by the exact rotation
exp(Omega dt / 2) of the new body rates, renormalised every step. Rotor speeds follow their
command through the motor lag (motors.py) and the forces of a step use the speeds at its start.

Ground contact (z at or below the ground height): the ground carries the vehicle without
penetration (z clamped, downward velocity removed, no bounce); while it carries load, Coulomb
friction removes horizontal speed (static when the horizontal push is below mu times the load)
and the body rates are zeroed (landing gear resists rotation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.geometry import quat_to_rotation
from gcs.sim_agents.aerodynamics import rotor_wrench
from gcs.sim_agents.effects import EffectParams, external_acceleration, thrust_factor
from gcs.sim_agents.motors import motor_step
from gcs.types import GRAVITY_M_S2, QuadState
from gcs.vehicle import VehicleParams

GROUND_FRICTION_COEFFICIENT = 1.0
"""Coulomb friction coefficient mu between landing gear and ground [-]."""
LANDED_SPEED_M_S = 0.1
"""Speed [m/s] under which a vehicle on the ground with thrust below its weight counts as landed."""
CONTACT_TOLERANCE_M = 1e-6
"""A vehicle within this height [m] of the ground is in contact."""


@dataclass(frozen=True, slots=True)
class ProcessNoise:
    """White process noise added every physics step.

    Attributes:
        acceleration_std_m_s2: standard deviation of each world-axis acceleration sample [m/s^2].
        angular_acceleration_std_rad_s2: standard deviation of each body-axis angular acceleration [rad/s^2].
    """

    acceleration_std_m_s2: float = 0.0
    angular_acceleration_std_rad_s2: float = 0.0

    def __post_init__(self) -> None:
        if not (self.acceleration_std_m_s2 >= 0.0 and self.angular_acceleration_std_rad_s2 >= 0.0):
            raise ValueError("process noise standard deviations must be >= 0")


@dataclass(frozen=True, slots=True)
class PhysicsContext:
    """Everything constant across steps that the physics step needs (build once, reuse).

    Attributes:
        params: vehicle parameters (N agents).
        effects: effect parameters (N agents).
        dt: physics step [s].
        decay_up, decay_down: motor lag factors exp(-dt / tau), shape (N, 1).
        ground_z_m: ground height [m; ENU z].
    """

    params: VehicleParams
    effects: EffectParams
    dt: float
    decay_up: np.ndarray
    decay_down: np.ndarray
    ground_z_m: float = 0.0

    @staticmethod
    def build(params: VehicleParams, effects: EffectParams, dt: float, ground_z_m: float = 0.0) -> PhysicsContext:
        if not dt > 0.0:
            raise ValueError(f"physics step dt must be > 0 s, got {dt}")
        if effects.count != params.count:
            raise ValueError(f"{effects.count} effect rows for {params.count} vehicles")
        return PhysicsContext(
            params=params,
            effects=effects,
            dt=float(dt),
            decay_up=np.exp(-dt / params.time_constant_up)[:, None],
            decay_down=np.exp(-dt / params.time_constant_down)[:, None],
            ground_z_m=float(ground_z_m),
        )


@dataclass(frozen=True, slots=True)
class StepResult:
    """New state after a physics step and the per-agent ground flags.

    Attributes:
        state: the state at t + dt.
        landed: (N,) bool: on the ground, slower than LANDED_SPEED_M_S, thrust below weight.
        on_ground: (N,) bool: in contact with the ground.
    """

    state: QuadState
    landed: np.ndarray
    on_ground: np.ndarray


def integrate_attitude(quaternion: np.ndarray, body_rates: np.ndarray, dt: float) -> np.ndarray:
    """q ⊗ exp(Omega dt / 2), renormalised: the exact rotation for rates held over the step, shape (N, 4)."""
    half = 0.5 * dt * body_rates
    angle = np.sqrt(np.sum(half * half, axis=1))
    # sin(a)/a, with its series near 0 to avoid 0/0.
    small = angle < 1e-8
    sinc = np.where(small, 1.0 - angle * angle / 6.0, np.sin(angle) / np.where(small, 1.0, angle))
    dw = np.cos(angle)
    dx, dy, dz = half[:, 0] * sinc, half[:, 1] * sinc, half[:, 2] * sinc
    w, x, y, z = quaternion[:, 0], quaternion[:, 1], quaternion[:, 2], quaternion[:, 3]
    out = np.empty_like(quaternion)
    out[:, 0] = w * dw - x * dx - y * dy - z * dz
    out[:, 1] = w * dx + x * dw + y * dz - z * dy
    out[:, 2] = w * dy - x * dz + y * dw + z * dx
    out[:, 3] = w * dz + x * dy - y * dx + z * dw
    out /= np.sqrt(np.sum(out * out, axis=1))[:, None]
    return out


def physics_step(
    state: QuadState,
    rotor_speed_command: np.ndarray,
    context: PhysicsContext,
    *,
    time_s: float = 0.0,
    noise: ProcessNoise | None = None,
    rng: np.random.Generator | None = None,
) -> StepResult:
    """Advance N quadrotors by one physics step of `context.dt` seconds.

    Args:
        state: current state (N agents).
        rotor_speed_command: commanded rotor speeds [rad/s], shape (N, 4); clipped to each vehicle's range.
        context: parameters, effects, step size and ground height.
        time_s: simulated time at the start of the step [s] (battery sag).
        noise: optional process noise; needs `rng`.
        rng: the seeded generator that draws the noise.

    Returns:
        `StepResult` with the state at t + dt.
    """
    params, effects, dt = context.params, context.effects, context.dt
    position, velocity, body_rates = state.position, state.velocity, state.body_rates
    rotation = quat_to_rotation(state.quaternion)

    air_velocity = velocity - effects.wind_velocity if effects.has_wind else velocity
    air_velocity_body = np.matmul(air_velocity[:, None, :], rotation)[:, 0, :]  # R^T v_air
    factor = None
    if effects.has_thrust_factor:
        factor = thrust_factor(position[:, 2] - context.ground_z_m, time_s, effects)
    wrench = rotor_wrench(air_velocity_body, body_rates, state.rotor_speeds, params=params, thrust_factor=factor)

    # Translational dynamics: R F_b / m - g e3 (+ effects, + noise).
    acceleration = np.matmul(rotation, wrench.force[:, :, None])[:, :, 0] / params.mass[:, None]
    thrust_up = acceleration[:, 2] * params.mass  # world-z part of the rotor force [N]
    acceleration[:, 2] -= GRAVITY_M_S2
    extra = external_acceleration(position, velocity, rotation, effects)
    if extra is not None:
        acceleration += extra

    # Rotational dynamics: J^-1 (M - Omega x J Omega), J diagonal.
    inertia = params.inertia
    jw = inertia * body_rates
    gyro = np.empty_like(body_rates)
    gyro[:, 0] = body_rates[:, 1] * jw[:, 2] - body_rates[:, 2] * jw[:, 1]
    gyro[:, 1] = body_rates[:, 2] * jw[:, 0] - body_rates[:, 0] * jw[:, 2]
    gyro[:, 2] = body_rates[:, 0] * jw[:, 1] - body_rates[:, 1] * jw[:, 0]
    angular_acceleration = (wrench.torque - gyro) / inertia

    if noise is not None:
        if rng is None:
            raise ValueError("process noise needs a seeded numpy Generator (rng)")
        acceleration += noise.acceleration_std_m_s2 * rng.standard_normal(acceleration.shape)
        angular_acceleration += noise.angular_acceleration_std_rad_s2 * rng.standard_normal(body_rates.shape)

    new_velocity = velocity + acceleration * dt
    new_rates = body_rates + angular_acceleration * dt
    new_position = position + new_velocity * dt

    # Ground contact: no penetration, no bounce; friction and gear hold a loaded vehicle.
    ground = context.ground_z_m
    on_ground = new_position[:, 2] <= ground + CONTACT_TOLERANCE_M
    if np.any(on_ground):
        loaded = on_ground & (acceleration[:, 2] < 0.0)
        new_position[:, 2] = np.where(on_ground, np.maximum(new_position[:, 2], ground), new_position[:, 2])
        new_velocity[:, 2] = np.where(on_ground, np.maximum(new_velocity[:, 2], 0.0), new_velocity[:, 2])
        # Coulomb friction: the load mu * (-a_z) removes up to mu * |a_z| * dt of horizontal speed.
        horizontal = new_velocity[:, :2]
        speed = np.sqrt(np.sum(horizontal * horizontal, axis=1))
        loss = GROUND_FRICTION_COEFFICIENT * np.maximum(-acceleration[:, 2], 0.0) * dt
        keep = np.where(loaded, np.maximum(speed - loss, 0.0) / np.maximum(speed, 1e-12), 1.0)
        new_velocity[:, :2] = horizontal * keep[:, None]
        new_position[:, :2] = position[:, :2] + new_velocity[:, :2] * dt
        new_rates = np.where(loaded[:, None], 0.0, new_rates)
        speed_total = np.sqrt(np.sum(new_velocity * new_velocity, axis=1))
        landed = on_ground & (speed_total < LANDED_SPEED_M_S) & (thrust_up < params.mass * GRAVITY_M_S2)
    else:
        landed = on_ground

    new_state = QuadState(
        position=new_position,
        velocity=new_velocity,
        quaternion=integrate_attitude(state.quaternion, new_rates, dt),
        body_rates=new_rates,
        rotor_speeds=motor_step(
            state.rotor_speeds,
            rotor_speed_command,
            decay_up=context.decay_up,
            decay_down=context.decay_down,
            params=params,
        ),
    )
    return StepResult(state=new_state, landed=landed, on_ground=on_ground)
