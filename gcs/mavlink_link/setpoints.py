"""Outgoing setpoint and mocap messages from our ENU/FLU quantities (pure encoders).

Position targets carry position + velocity + acceleration + yaw (type_mask 2048, DESIGN
§9); NaN fields are marked ignored. Attitude targets carry a normalised collective thrust:
PX4 takes thrust in [0, 1], so `ThrustScale` maps our thrust [N] by the vehicle's maximum
thrust, or by its measured hover throttle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gcs import frames
from gcs.mavlink_link.protocol import (
    ATTITUDE_IGNORE_BODY_RATES,
    AUTOPILOT_COMPONENT_ID,
    IGNORE_ACCELERATION,
    IGNORE_POSITION,
    IGNORE_VELOCITY,
    IGNORE_YAW,
    IGNORE_YAW_RATE,
    MAV,
)
from gcs.types import GRAVITY_M_S2

SetpointKind = Literal["position", "attitude"]
"""What a vehicle is streamed: SET_POSITION_TARGET_LOCAL_NED or SET_ATTITUDE_TARGET."""


@dataclass(frozen=True, slots=True)
class ThrustScale:
    """Collective thrust [N] -> PX4 normalised thrust [0, 1].

    Either `max_thrust_n` (thrust / max) or `hover_thrust` with `mass_kg`
    (thrust / (m g) * hover_thrust, PX4's MPC_THR_HOVER convention) must be given.
    """

    max_thrust_n: float | None = None
    hover_thrust: float | None = None
    mass_kg: float | None = None

    def __post_init__(self) -> None:
        if self.max_thrust_n is None and (self.hover_thrust is None or self.mass_kg is None):
            raise ValueError("ThrustScale needs max_thrust_n, or hover_thrust together with mass_kg")
        if self.max_thrust_n is not None and not self.max_thrust_n > 0.0:
            raise ValueError(f"max_thrust_n must be > 0, got {self.max_thrust_n}")
        if self.hover_thrust is not None and not 0.0 < self.hover_thrust < 1.0:
            raise ValueError(f"hover_thrust must be in (0, 1), got {self.hover_thrust}")

    def normalise(self, thrust_n: np.ndarray | float) -> np.ndarray:
        """Thrust [N] (...,) -> [0, 1] (...,)."""
        thrust = np.asarray(thrust_n, dtype=float)
        if self.max_thrust_n is not None:
            value = thrust / self.max_thrust_n
        else:
            assert self.hover_thrust is not None and self.mass_kg is not None
            value = thrust / (self.mass_kg * GRAVITY_M_S2) * self.hover_thrust
        return np.clip(value, 0.0, 1.0)


def _finite_or_zero(values: np.ndarray) -> tuple[list[float], bool]:
    finite = bool(np.all(np.isfinite(values)))
    return ([float(v) for v in values] if finite else [0.0, 0.0, 0.0]), finite


def position_target(
    time_boot_ms: int,
    target_system: int,
    position_m: np.ndarray,
    velocity_m_s: np.ndarray,
    acceleration_m_s2: np.ndarray,
    yaw_rad: float,
    yaw_rate_rad_s: float = math.nan,
) -> MAV.MAVLink_set_position_target_local_ned_message:
    """SET_POSITION_TARGET_LOCAL_NED from an ENU reference (position [m], velocity [m/s], acceleration
    [m/s^2], each (3,), yaw [rad] ENU); a NaN field is ignored by the vehicle."""
    position, has_position = _finite_or_zero(frames.enu_to_ned(position_m))
    velocity, has_velocity = _finite_or_zero(frames.enu_to_ned(velocity_m_s))
    acceleration, has_acceleration = _finite_or_zero(frames.enu_to_ned(acceleration_m_s2))
    mask = 0
    mask |= 0 if has_position else IGNORE_POSITION
    mask |= 0 if has_velocity else IGNORE_VELOCITY
    mask |= 0 if has_acceleration else IGNORE_ACCELERATION
    yaw = float(frames.yaw_enu_to_ned(yaw_rad)) if math.isfinite(yaw_rad) else 0.0
    mask |= 0 if math.isfinite(yaw_rad) else IGNORE_YAW
    yaw_rate = float(frames.yaw_rate_enu_to_ned(yaw_rate_rad_s)) if math.isfinite(yaw_rate_rad_s) else 0.0
    mask |= 0 if math.isfinite(yaw_rate_rad_s) else IGNORE_YAW_RATE
    return MAV.MAVLink_set_position_target_local_ned_message(
        time_boot_ms & 0xFFFFFFFF,
        target_system,
        AUTOPILOT_COMPONENT_ID,
        MAV.MAV_FRAME_LOCAL_NED,
        mask,
        *position,
        *velocity,
        *acceleration,
        yaw,
        yaw_rate,
    )


def attitude_target(
    time_boot_ms: int,
    target_system: int,
    quaternion: np.ndarray,
    thrust_normalised: float,
    body_rates_rad_s: np.ndarray | None = None,
) -> MAV.MAVLink_set_attitude_target_message:
    """SET_ATTITUDE_TARGET from an attitude wxyz body(FLU)->world(ENU) (4,), thrust in [0, 1] and
    optional feed-forward body rates [rad/s; FLU] (3,) (ignored when None)."""
    q_ned = frames.quat_enu_flu_to_ned_frd(np.asarray(quaternion, dtype=float))
    mask = 0
    if body_rates_rad_s is None:
        rates = [0.0, 0.0, 0.0]
        mask |= ATTITUDE_IGNORE_BODY_RATES
    else:
        rates = [float(v) for v in frames.flu_to_frd(body_rates_rad_s)]
    return MAV.MAVLink_set_attitude_target_message(
        time_boot_ms & 0xFFFFFFFF,
        target_system,
        AUTOPILOT_COMPONENT_ID,
        mask,
        [float(v) for v in q_ned],
        *rates,
        float(np.clip(thrust_normalised, 0.0, 1.0)),
    )


def vision_position_estimate(
    time_usec: int, position_m: np.ndarray, quaternion: np.ndarray
) -> MAV.MAVLink_vision_position_estimate_message:
    """VISION_POSITION_ESTIMATE (NED position, FRD roll/pitch/yaw) from a mocap pose in ENU/FLU."""
    ned = frames.enu_to_ned(position_m)
    roll, pitch, yaw = frames.euler_frd_from_quat_ned(frames.quat_enu_flu_to_ned_frd(quaternion))
    return MAV.MAVLink_vision_position_estimate_message(
        int(time_usec), float(ned[0]), float(ned[1]), float(ned[2]), float(roll), float(pitch), float(yaw)
    )


def mocap_odometry(time_usec: int, position_m: np.ndarray, quaternion: np.ndarray) -> MAV.MAVLink_odometry_message:
    """ODOMETRY with pose only (velocity unknown = NaN), frame LOCAL_FRD, child BODY_FRD, from ENU/FLU."""
    ned = frames.enu_to_ned(position_m)
    q_ned = frames.quat_enu_flu_to_ned_frd(quaternion)
    nan = float("nan")
    unknown_covariance = [nan] + [0.0] * 20
    return MAV.MAVLink_odometry_message(
        int(time_usec),
        MAV.MAV_FRAME_LOCAL_FRD,
        MAV.MAV_FRAME_BODY_FRD,
        float(ned[0]),
        float(ned[1]),
        float(ned[2]),
        [float(v) for v in q_ned],
        nan,
        nan,
        nan,
        nan,
        nan,
        nan,
        unknown_covariance,
        unknown_covariance,
        0,
        MAV.MAV_ESTIMATOR_TYPE_VISION,
        100,
    )
