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

from gcs.sim_agents.aerodynamics import RotorConstants, rotor_wrench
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
    """Everything constant across steps that the physics step needs (build once with `build`, reuse).

    Attributes:
        params: vehicle parameters (N agents).
        effects: effect parameters (N agents).
        dt: physics step [s].
        ground_z_m: ground height [m; ENU z].
        rotor: rotor constants laid out for `rotor_wrench`.
        decay_up, decay_down: motor lag factors exp(-dt / tau), shape (N, 1).
        inverse_mass: 1 / m [1/kg], (N,); weight: m g [N], (N,); inverse_inertia: 1 / J [1/(kg m^2)], (N, 3).
        has_wind, has_thrust_factor, has_external: which effect terms are nonzero for some agent.
    """

    params: VehicleParams
    effects: EffectParams
    dt: float
    ground_z_m: float
    rotor: RotorConstants
    decay_up: np.ndarray
    decay_down: np.ndarray
    inverse_mass: np.ndarray
    weight: np.ndarray
    inverse_inertia: np.ndarray
    has_wind: bool
    has_thrust_factor: bool
    has_external: bool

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
            ground_z_m=float(ground_z_m),
            rotor=RotorConstants.from_params(params),
            decay_up=np.exp(-dt / params.time_constant_up)[:, None],
            decay_down=np.exp(-dt / params.time_constant_down)[:, None],
            inverse_mass=1.0 / params.mass,
            weight=params.mass * GRAVITY_M_S2,
            inverse_inertia=1.0 / params.inertia,
            has_wind=effects.has_wind,
            has_thrust_factor=effects.has_thrust_factor,
            has_external=bool(np.any(effects.wind_acceleration)) or effects.has_drag or effects.has_downwash,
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
    hx = (0.5 * dt) * body_rates[:, 0]
    hy = (0.5 * dt) * body_rates[:, 1]
    hz = (0.5 * dt) * body_rates[:, 2]
    angle = np.sqrt(hx * hx + hy * hy + hz * hz)
    # sin(a)/a, with its series near 0 to avoid 0/0.
    small = angle < 1e-8
    sinc = np.where(small, 1.0 - angle * angle / 6.0, np.sin(angle) / np.where(small, 1.0, angle))
    dw = np.cos(angle)
    dx, dy, dz = hx * sinc, hy * sinc, hz * sinc
    w, x, y, z = quaternion[:, 0], quaternion[:, 1], quaternion[:, 2], quaternion[:, 3]
    nw = w * dw - x * dx - y * dy - z * dz
    nx = w * dx + x * dw + y * dz - z * dy
    ny = w * dy - x * dz + y * dw + z * dx
    nz = w * dz + x * dy - y * dx + z * dw
    scale = 1.0 / np.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    out = np.empty_like(quaternion)
    out[:, 0] = nw * scale
    out[:, 1] = nx * scale
    out[:, 2] = ny * scale
    out[:, 3] = nz * scale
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
    effects, dt = context.effects, context.dt
    position, velocity, body_rates = state.position, state.velocity, state.body_rates
    # Rotation matrix entries R_ij (body -> world) as (N,) columns: cheaper than (N, 3, 3) matmuls.
    q = state.quaternion
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
    r00, r01, r02 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)
    r10, r11, r12 = 2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)
    r20, r21, r22 = 2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)

    air = velocity - effects.wind_velocity if context.has_wind else velocity
    ax_, ay_, az_ = air[:, 0], air[:, 1], air[:, 2]
    air_body = np.empty_like(velocity)  # R^T v_air
    air_body[:, 0] = r00 * ax_ + r10 * ay_ + r20 * az_
    air_body[:, 1] = r01 * ax_ + r11 * ay_ + r21 * az_
    air_body[:, 2] = r02 * ax_ + r12 * ay_ + r22 * az_
    factor = None
    if context.has_thrust_factor:
        factor = thrust_factor(position[:, 2] - context.ground_z_m, time_s, effects)
    wrench = rotor_wrench(air_body, body_rates, state.rotor_speeds, rotor=context.rotor, thrust_factor=factor)

    # Translational dynamics: R F_b / m - g e3 (+ effects, + noise).
    fx, fy, fz = wrench.force[:, 0], wrench.force[:, 1], wrench.force[:, 2]
    thrust_up = r20 * fx + r21 * fy + r22 * fz  # world-z part of the rotor force [N]
    inverse_mass = context.inverse_mass
    acceleration = np.empty_like(velocity)
    acceleration[:, 0] = (r00 * fx + r01 * fy + r02 * fz) * inverse_mass
    acceleration[:, 1] = (r10 * fx + r11 * fy + r12 * fz) * inverse_mass
    acceleration[:, 2] = thrust_up * inverse_mass - GRAVITY_M_S2
    if context.has_external:
        rotation = np.stack(
            [np.stack([r00, r01, r02], -1), np.stack([r10, r11, r12], -1), np.stack([r20, r21, r22], -1)], -2
        )
        extra = external_acceleration(position, velocity, rotation, effects)
        if extra is not None:
            acceleration += extra

    # Rotational dynamics: J^-1 (M - Omega x J Omega), J diagonal.
    inertia = context.params.inertia
    jw = inertia * body_rates
    bx, by, bz = body_rates[:, 0], body_rates[:, 1], body_rates[:, 2]
    angular_acceleration = np.empty_like(body_rates)
    angular_acceleration[:, 0] = wrench.torque[:, 0] - (by * jw[:, 2] - bz * jw[:, 1])
    angular_acceleration[:, 1] = wrench.torque[:, 1] - (bz * jw[:, 0] - bx * jw[:, 2])
    angular_acceleration[:, 2] = wrench.torque[:, 2] - (bx * jw[:, 1] - by * jw[:, 0])
    angular_acceleration *= context.inverse_inertia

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
    if on_ground.any():
        loaded = on_ground & (acceleration[:, 2] < 0.0)
        new_position[:, 2] = np.where(on_ground, np.maximum(new_position[:, 2], ground), new_position[:, 2])
        new_velocity[:, 2] = np.where(on_ground, np.maximum(new_velocity[:, 2], 0.0), new_velocity[:, 2])
        # Coulomb friction: the load mu * (-a_z) removes up to mu * |a_z| * dt of horizontal speed.
        vx, vy = new_velocity[:, 0], new_velocity[:, 1]
        speed = np.sqrt(vx * vx + vy * vy)
        loss = GROUND_FRICTION_COEFFICIENT * np.maximum(-acceleration[:, 2], 0.0) * dt
        keep = np.where(loaded, np.maximum(speed - loss, 0.0) / np.maximum(speed, 1e-12), 1.0)
        new_velocity[:, :2] *= keep[:, None]
        new_position[:, :2] = position[:, :2] + new_velocity[:, :2] * dt
        new_rates = np.where(loaded[:, None], 0.0, new_rates)
        vz = new_velocity[:, 2]
        still = vx * vx + vy * vy + vz * vz < LANDED_SPEED_M_S**2  # vx, vy are views: already after friction
        landed = on_ground & still & (thrust_up < context.weight)
    else:
        landed = on_ground

    new_state = QuadState(
        position=new_position,
        velocity=new_velocity,
        quaternion=integrate_attitude(q, new_rates, dt),
        body_rates=new_rates,
        rotor_speeds=motor_step(
            state.rotor_speeds,
            rotor_speed_command,
            decay_up=context.decay_up,
            decay_down=context.decay_down,
            params=context.params,
        ),
    )
    return StepResult(state=new_state, landed=landed, on_ground=on_ground)
