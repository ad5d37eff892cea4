"""PX4-like multicopter position control for the emulator: P on position, PI on velocity (pure).

PX4's MulticopterPositionControl cascade: velocity setpoint = feed-forward + K_p (p_r - p),
clamped to the speed limits; acceleration = feed-forward + K_v (v_sp - v) + integral. The
acceleration then goes through our flatness map and the simulator's PX4-like inner loop.
Gains are PX4's defaults (MPC_XY_P, MPC_XY_VEL_P_ACC, MPC_XY_VEL_I_ACC, MPC_Z_P,
MPC_Z_VEL_P_ACC, MPC_Z_VEL_I_ACC). Arrays: (N, 3) ENU, masks (N,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Px4PositionGains:
    """PX4 defaults (v1.14) with units; horizontal and vertical axes separately."""

    position_p_xy: float = 0.95
    """MPC_XY_P [1/s]."""
    position_p_z: float = 1.0
    """MPC_Z_P [1/s]."""
    velocity_p_xy: float = 1.8
    """MPC_XY_VEL_P_ACC [1/s]."""
    velocity_i_xy: float = 0.4
    """MPC_XY_VEL_I_ACC [1/s^2]."""
    velocity_p_z: float = 4.0
    """MPC_Z_VEL_P_ACC [1/s]."""
    velocity_i_z: float = 2.0
    """MPC_Z_VEL_I_ACC [1/s^2]."""
    max_speed_xy_m_s: float = 12.0
    """MPC_XY_VEL_MAX [m/s]."""
    max_speed_up_m_s: float = 3.0
    """MPC_Z_VEL_MAX_UP [m/s]."""
    max_speed_down_m_s: float = 1.5
    """MPC_Z_VEL_MAX_DN [m/s]."""
    max_acceleration_m_s2: float = 15.0
    """Largest acceleration setpoint magnitude per axis [m/s^2]."""
    integral_limit_m_s2: float = 3.0
    """Clamp of the velocity integral per axis [m/s^2]."""


def position_control(
    position: np.ndarray,
    velocity: np.ndarray,
    reference_position: np.ndarray,
    reference_velocity: np.ndarray,
    reference_acceleration: np.ndarray,
    use_position: np.ndarray,
    integral: np.ndarray,
    dt: float,
    gains: Px4PositionGains,
) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration setpoint [m/s^2; ENU] (N, 3) and the new velocity integral (N, 3).

    Args:
        position, velocity: the vehicles [m], [m/s] (N, 3).
        reference_position, reference_velocity, reference_acceleration: (N, 3); NaN = not given.
        use_position: (N, 3) bool, per axis whether the position reference is tracked
            (False: velocity control on that axis).
        integral: velocity-loop integral (N, 3) [m/s^2].
        dt: control period [s].
        gains: PX4 gains.
    """
    kp = np.array([gains.position_p_xy, gains.position_p_xy, gains.position_p_z])
    kv = np.array([gains.velocity_p_xy, gains.velocity_p_xy, gains.velocity_p_z])
    ki = np.array([gains.velocity_i_xy, gains.velocity_i_xy, gains.velocity_i_z])
    position_error = np.where(use_position, np.nan_to_num(reference_position - position), 0.0)
    velocity_sp = np.nan_to_num(reference_velocity) + kp * position_error
    horizontal = np.linalg.norm(velocity_sp[:, :2], axis=1, keepdims=True)
    velocity_sp[:, :2] *= np.minimum(1.0, gains.max_speed_xy_m_s / np.maximum(horizontal, 1e-9))
    velocity_sp[:, 2] = np.clip(velocity_sp[:, 2], -gains.max_speed_down_m_s, gains.max_speed_up_m_s)
    velocity_error = velocity_sp - velocity
    integral = np.clip(integral + ki * velocity_error * dt, -gains.integral_limit_m_s2, gains.integral_limit_m_s2)
    acceleration = np.nan_to_num(reference_acceleration) + kv * velocity_error + integral
    limit = gains.max_acceleration_m_s2
    return np.clip(acceleration, -limit, limit), integral
