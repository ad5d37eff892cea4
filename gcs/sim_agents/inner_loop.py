"""PX4-like inner loop of N vehicles: attitude P -> body-rate PID -> mixer -> rotor speed commands.

Follows PX4's multicopter AttitudeControl / RateControl with gains in SI units of angular
acceleration (`gcs.vehicle.InnerLoopConfig`; torque = J x angular acceleration):
  - collective thrust clipped to [min_thrust_fraction x max, max], tilt of the setpoint
    limited to max_tilt_rad (yaw kept);
  - attitude error from the quaternion, with roll/pitch (the thrust direction) prioritised
    over yaw: the yaw part of the setpoint is weighted by P_yaw / P_roll_pitch and the yaw
    gain raised to P_roll_pitch, so small yaw errors see P_yaw (PX4 v1.8 AttitudeControl);
  - body-rate setpoint = P x error + feed-forward, clipped to max_rates;
  - rate PID with the D term on the measured angular acceleration, an integral clamped to
    rate_integral_limit, frozen on axes the mixer saturated and reset while landed;
  - `mixer.mix` turns thrust + torque into rotor thrusts; w_cmd = sqrt(f / k_t).
A command with `AttitudeTarget.torque` set bypasses the attitude and rate loops.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.geometry import quat_multiply
from gcs.sim_agents.mixer import mix
from gcs.types import AttitudeTarget
from gcs.vehicle import VehicleConfig, VehicleParams

INTEGRAL_FADE_RATE_RAD_S = np.radians(400.0)
"""PX4 RateControl: the integral gain fades as (1 - (e / 400 deg/s)^2) with the rate error e [rad/s]."""
_PARALLEL_EPS = 1e-6


@dataclass(frozen=True, slots=True)
class InnerLoopParams:
    """Inner-loop gains of N vehicles (from `InnerLoopConfig`), shapes (N, 3) per axis or (N,).

    Attributes:
        attitude_p: [1/s]; rate_p [1/s]; rate_i [1/s^2]; rate_d [-] (angular acceleration gains).
        integral_limit: [rad/s^2], (N, 1).
        max_rates: [rad/s].
        max_tilt: [rad], (N,).
        min_thrust_fraction: [-], (N,).
        yaw_weight: clip(P_yaw / P_roll_pitch, 0, 1), (N, 1), with P_roll_pitch the mean roll/pitch gain.
        error_gain: (P_roll, P_pitch, P_roll_pitch) [1/s]: the gain applied to the yaw-weighted error,
            so that a small pure yaw error still sees P_yaw (PX4 v1.8 AttitudeControl).
    """

    attitude_p: np.ndarray
    rate_p: np.ndarray
    rate_i: np.ndarray
    rate_d: np.ndarray
    integral_limit: np.ndarray
    max_rates: np.ndarray
    max_tilt: np.ndarray
    min_thrust_fraction: np.ndarray
    yaw_weight: np.ndarray
    error_gain: np.ndarray

    @staticmethod
    def from_configs(configs: Sequence[VehicleConfig]) -> InnerLoopParams:
        loops = [c.inner_loop for c in configs]
        attitude_p = np.array([c.attitude_p for c in loops], dtype=float)
        roll_pitch_p = 0.5 * (attitude_p[:, 0:1] + attitude_p[:, 1:2])
        error_gain = attitude_p.copy()
        error_gain[:, 2:3] = roll_pitch_p
        return InnerLoopParams(
            attitude_p=attitude_p,
            rate_p=np.array([c.rate_p for c in loops], dtype=float),
            rate_i=np.array([c.rate_i for c in loops], dtype=float),
            rate_d=np.array([c.rate_d for c in loops], dtype=float),
            integral_limit=np.array([[c.rate_integral_limit_rad_s2] for c in loops], dtype=float),
            max_rates=np.array([c.max_rates_rad_s for c in loops], dtype=float),
            max_tilt=np.array([c.max_tilt_rad for c in loops], dtype=float),
            min_thrust_fraction=np.array([c.min_thrust_fraction for c in loops], dtype=float),
            yaw_weight=np.clip(attitude_p[:, 2:3] / roll_pitch_p, 0.0, 1.0),
            error_gain=error_gain,
        )


@dataclass(frozen=True, slots=True)
class InnerLoopState:
    """Memory of the rate loop.

    Attributes:
        rate_integral: integral term [rad/s^2; FLU], shape (N, 3).
        previous_rates: body rates of the previous step [rad/s], shape (N, 3) (D term).
        saturated_positive / saturated_negative: mixer saturation per axis of the previous step, (N, 3) bool.
    """

    rate_integral: np.ndarray
    previous_rates: np.ndarray
    saturated_positive: np.ndarray
    saturated_negative: np.ndarray

    @staticmethod
    def initial(body_rates: np.ndarray) -> InnerLoopState:
        n = body_rates.shape[0]
        return InnerLoopState(
            rate_integral=np.zeros((n, 3)),
            previous_rates=np.array(body_rates, dtype=float, copy=True),
            saturated_positive=np.zeros((n, 3), dtype=bool),
            saturated_negative=np.zeros((n, 3), dtype=bool),
        )


def _conjugate(q: np.ndarray) -> np.ndarray:
    out = -q
    out[:, 0] = q[:, 0]
    return out


def _body_z(q: np.ndarray) -> np.ndarray:
    """Third column of R(q): the body z axis in the world frame, shape (N, 3)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)], axis=1)


def _rotation_between(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shortest-arc quaternion taking unit vectors a to b (N, 3), and a mask where it is undefined (antiparallel)."""
    q = np.empty((a.shape[0], 4))
    q[:, 0] = 1.0 + np.sum(a * b, axis=1)
    q[:, 1] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    q[:, 2] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    q[:, 3] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    norm = np.sqrt(np.sum(q * q, axis=1))
    degenerate = norm < _PARALLEL_EPS
    q /= np.where(degenerate, 1.0, norm)[:, None]
    return q, degenerate


def limit_tilt(quaternion: np.ndarray, max_tilt_rad: np.ndarray) -> np.ndarray:
    """Attitude setpoints (N, 4) with the body z axis at most `max_tilt_rad` (N,) from vertical, heading kept."""
    body_z = _body_z(quaternion)
    too_steep = body_z[:, 2] < np.cos(max_tilt_rad)
    if not np.any(too_steep):
        return quaternion
    # q = q_tilt ⊗ q_yaw with q_tilt the shortest arc e3 -> body z; shrink q_tilt's angle.
    e3 = np.broadcast_to(np.array([0.0, 0.0, 1.0]), body_z.shape)
    tilt, degenerate = _rotation_between(e3, body_z)
    tilt[degenerate] = (0.0, 1.0, 0.0, 0.0)  # upside down: tilt about the body x axis
    yaw_part = quat_multiply(_conjugate(tilt), quaternion)
    axis = tilt[:, 1:] / np.maximum(np.linalg.norm(tilt[:, 1:], axis=1, keepdims=True), 1e-12)
    half = 0.5 * max_tilt_rad
    limited_tilt = np.concatenate([np.cos(half)[:, None], axis * np.sin(half)[:, None]], axis=1)
    limited = quat_multiply(limited_tilt, yaw_part)
    return np.where(too_steep[:, None], limited, quaternion)


def attitude_rate_setpoint(
    quaternion: np.ndarray, setpoint: np.ndarray, error_gain: np.ndarray, yaw_weight: np.ndarray
) -> np.ndarray:
    """PX4 AttitudeControl::update: body-rate setpoint [rad/s; FLU] (N, 3) from the attitude error.

    The setpoint is first reduced to the rotation that only aligns the thrust axis, then the
    yaw part is added back scaled by `yaw_weight` (N, 1), so tilt errors are corrected first;
    the error (2 x imaginary part of the error quaternion) is multiplied by `error_gain` (N, 3).
    """
    current_z = _body_z(quaternion)
    desired_z = _body_z(setpoint)
    reduced, degenerate = _rotation_between(current_z, desired_z)
    reduced = quat_multiply(reduced, quaternion)
    reduced = np.where(degenerate[:, None], setpoint, reduced)
    # The remaining rotation between reduced and full setpoint is about the thrust axis only.
    mix_q = quat_multiply(_conjugate(reduced), setpoint)
    mix_q = np.where(mix_q[:, :1] < 0.0, -mix_q, mix_q)
    half_yaw_w = np.arccos(np.clip(mix_q[:, 0:1], -1.0, 1.0))
    half_yaw_z = np.arcsin(np.clip(mix_q[:, 3:4], -1.0, 1.0))
    weighted = np.zeros_like(mix_q)
    weighted[:, 0:1] = np.cos(yaw_weight * half_yaw_w)
    weighted[:, 3:4] = np.sin(yaw_weight * half_yaw_z)
    target = quat_multiply(reduced, weighted)
    error = quat_multiply(_conjugate(quaternion), target)
    # 2 x imaginary part of the canonical error quaternion (sin(angle/2)-scaled axis).
    sign = np.where(error[:, :1] < 0.0, -2.0, 2.0)
    return error_gain * (sign * error[:, 1:])


def inner_loop_step(
    quaternion: np.ndarray,
    body_rates: np.ndarray,
    command: AttitudeTarget,
    loop_state: InnerLoopState,
    dt: float,
    *,
    gains: InnerLoopParams,
    params: VehicleParams,
    landed: np.ndarray | None = None,
) -> tuple[np.ndarray, InnerLoopState]:
    """One inner-loop update of N vehicles.

    Args:
        quaternion: current attitude, wxyz body->world, shape (N, 4).
        body_rates: current body rates [rad/s; FLU], shape (N, 3).
        command: thrust [N], attitude and rate feed-forward (or a torque) per vehicle.
        loop_state: rate-loop memory from the previous call.
        dt: time since the previous call [s].
        gains: inner-loop gains.
        params: vehicle parameters (inertia, allocation, rotor limits).
        landed: (N,) bool; the rate integral is held at zero while landed (PX4 does the same).

    Returns:
        Rotor speed commands [rad/s] (N, 4) and the new loop state.
    """
    max_thrust = params.max_thrust
    thrust = np.clip(command.thrust, gains.min_thrust_fraction * max_thrust, max_thrust)
    direct = None if command.torque is None else np.asarray(command.torque, dtype=float)
    # Rows of NaN in a direct torque mean "this agent has none" (mixed commands after a delay line).
    direct_rows = None if direct is None else ~np.isnan(direct).any(axis=1)
    if direct is not None and direct_rows is not None and direct_rows.all():
        return _finish(thrust, direct, loop_state.rate_integral, body_rates, params)
    norm = np.sqrt(np.sum(command.quaternion * command.quaternion, axis=1))[:, None]
    setpoint = limit_tilt(command.quaternion / norm, gains.max_tilt)
    rate_setpoint = attitude_rate_setpoint(quaternion, setpoint, gains.error_gain, gains.yaw_weight)
    rate_setpoint = np.clip(rate_setpoint + command.body_rates, -gains.max_rates, gains.max_rates)
    rate_error = rate_setpoint - body_rates
    angular_acceleration_measured = (body_rates - loop_state.previous_rates) / dt
    angular_acceleration = (
        gains.rate_p * rate_error + loop_state.rate_integral - gains.rate_d * angular_acceleration_measured
    )
    torque = params.inertia * angular_acceleration
    # Anti-windup (PX4 RateControl::updateIntegral): no integration further into saturation.
    windup_error = np.where(loop_state.saturated_positive, np.minimum(rate_error, 0.0), rate_error)
    windup_error = np.where(loop_state.saturated_negative, np.maximum(windup_error, 0.0), windup_error)
    fade = windup_error / INTEGRAL_FADE_RATE_RAD_S
    fade = np.maximum(1.0 - fade * fade, 0.0)
    integral = np.clip(
        loop_state.rate_integral + fade * gains.rate_i * windup_error * dt, -gains.integral_limit, gains.integral_limit
    )
    if landed is not None:
        integral = np.where(landed[:, None], 0.0, integral)
    if direct is not None and direct_rows is not None:
        torque = np.where(direct_rows[:, None], direct, torque)
        integral = np.where(direct_rows[:, None], loop_state.rate_integral, integral)
    return _finish(thrust, torque, integral, body_rates, params)


def _finish(
    thrust: np.ndarray, torque: np.ndarray, integral: np.ndarray, body_rates: np.ndarray, params: VehicleParams
) -> tuple[np.ndarray, InnerLoopState]:
    """Mix thrust and torque into rotor speed commands and package the loop state."""
    mixed = mix(thrust, torque, params)
    rotor_speed_command = np.sqrt(mixed.rotor_thrusts / params.motor_constant[:, None])
    new_state = InnerLoopState(
        rate_integral=integral,
        previous_rates=body_rates,
        saturated_positive=mixed.saturated_positive,
        saturated_negative=mixed.saturated_negative,
    )
    return rotor_speed_command, new_state
