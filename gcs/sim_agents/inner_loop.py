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
from gcs.sim_agents.mixer import MixerParams, mix
from gcs.types import AttitudeTarget
from gcs.vehicle import VehicleConfig, VehicleParams

INTEGRAL_FADE_RATE_RAD_S = np.radians(400.0)
"""PX4 RateControl: the integral gain fades as (1 - (e / 400 deg/s)^2) with the rate error e [rad/s]."""
_PARALLEL_EPS = 1e-6


@dataclass(frozen=True, slots=True)
class InnerLoopParams:
    """Inner-loop gains and vehicle constants of N vehicles, shapes (N, 3) per axis or (N,).

    Attributes:
        attitude_p: [1/s]; rate_p [1/s]; rate_i [1/s^2]; rate_d [-] (angular acceleration gains).
        integral_limit: [rad/s^2], (N, 1).
        max_rates: [rad/s].
        max_tilt: [rad], (N,); cos_max_tilt: its cosine, (N,).
        min_thrust, max_thrust: collective thrust range [N], (N,).
        yaw_weight: clip(P_yaw / P_roll_pitch, 0, 1), (N,), with P_roll_pitch the mean roll/pitch gain.
        error_gain: (P_roll, P_pitch, P_roll_pitch) [1/s]: the gain applied to the yaw-weighted error,
            so that a small pure yaw error still sees P_yaw (PX4 v1.8 AttitudeControl).
        inertia: (Ixx, Iyy, Izz) [kg m^2], (N, 3).
        mixer: allocation constants.
    """

    attitude_p: np.ndarray
    rate_p: np.ndarray
    rate_i: np.ndarray
    rate_d: np.ndarray
    integral_limit: np.ndarray
    max_rates: np.ndarray
    max_tilt: np.ndarray
    cos_max_tilt: np.ndarray
    min_thrust: np.ndarray
    max_thrust: np.ndarray
    yaw_weight: np.ndarray
    error_gain: np.ndarray
    inertia: np.ndarray
    mixer: MixerParams

    @staticmethod
    def from_configs(configs: Sequence[VehicleConfig], params: VehicleParams | None = None) -> InnerLoopParams:
        """Gains of each config; `params` (the same vehicles stacked) is built when not given."""
        params = VehicleParams.from_configs(configs) if params is None else params
        if params.count != len(configs):
            raise ValueError(f"{len(configs)} configs for {params.count} vehicle parameter rows")
        loops = [c.inner_loop for c in configs]
        attitude_p = np.array([c.attitude_p for c in loops], dtype=float)
        roll_pitch_p = 0.5 * (attitude_p[:, 0] + attitude_p[:, 1])
        error_gain = attitude_p.copy()
        error_gain[:, 2] = roll_pitch_p
        max_tilt = np.array([c.max_tilt_rad for c in loops], dtype=float)
        max_thrust = params.max_thrust
        return InnerLoopParams(
            attitude_p=attitude_p,
            rate_p=np.array([c.rate_p for c in loops], dtype=float),
            rate_i=np.array([c.rate_i for c in loops], dtype=float),
            rate_d=np.array([c.rate_d for c in loops], dtype=float),
            integral_limit=np.array([[c.rate_integral_limit_rad_s2] for c in loops], dtype=float),
            max_rates=np.array([c.max_rates_rad_s for c in loops], dtype=float),
            max_tilt=max_tilt,
            cos_max_tilt=np.cos(max_tilt),
            min_thrust=np.array([c.min_thrust_fraction for c in loops], dtype=float) * max_thrust,
            max_thrust=max_thrust,
            yaw_weight=np.clip(attitude_p[:, 2] / roll_pitch_p, 0.0, 1.0),
            error_gain=error_gain,
            inertia=params.inertia.copy(),
            mixer=MixerParams.from_params(params),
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


def _body_z(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Third column of R(q): the body z axis in the world frame, as three (N,) columns."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return 2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)


def limit_tilt(quaternion: np.ndarray, max_tilt_rad: np.ndarray) -> np.ndarray:
    """Attitude setpoints (N, 4) with the body z axis at most `max_tilt_rad` (N,) from vertical, heading kept."""
    zx, zy, zz = _body_z(quaternion)
    too_steep = zz < np.cos(max_tilt_rad)
    if not too_steep.any():
        return quaternion
    # q = q_tilt ⊗ q_yaw with q_tilt the shortest arc e3 -> body z (axis e3 x z); shrink q_tilt's angle.
    tilt = np.stack([1.0 + zz, -zy, zx, np.zeros_like(zz)], axis=1)
    norm = np.sqrt(np.sum(tilt * tilt, axis=1))
    degenerate = norm < _PARALLEL_EPS
    tilt = np.where(
        degenerate[:, None], np.array([0.0, 1.0, 0.0, 0.0]), tilt / np.where(degenerate, 1.0, norm)[:, None]
    )
    yaw_part = quat_multiply(_conjugate(tilt), quaternion)
    axis = tilt[:, 1:] / np.maximum(np.linalg.norm(tilt[:, 1:], axis=1, keepdims=True), 1e-12)
    half = 0.5 * np.broadcast_to(max_tilt_rad, zz.shape)
    limited_tilt = np.concatenate([np.cos(half)[:, None], axis * np.sin(half)[:, None]], axis=1)
    limited = quat_multiply(limited_tilt, yaw_part)
    return np.where(too_steep[:, None], limited, quaternion)


def attitude_rate_setpoint(
    quaternion: np.ndarray, setpoint: np.ndarray, error_gain: np.ndarray, yaw_weight: np.ndarray
) -> np.ndarray:
    """PX4 AttitudeControl::update: body-rate setpoint [rad/s; FLU] (N, 3) from the attitude error.

    The setpoint is first reduced to the rotation that only aligns the thrust axis, then the
    yaw part is added back scaled by `yaw_weight` (N,), so tilt errors are corrected first;
    the error (2 x imaginary part of the error quaternion) is multiplied by `error_gain` (N, 3).
    Written out per component on (N,) columns, which is several times faster than (N, 4) products.
    """
    w, x, y, z = quaternion[:, 0], quaternion[:, 1], quaternion[:, 2], quaternion[:, 3]
    dw, dx, dy, dz = setpoint[:, 0], setpoint[:, 1], setpoint[:, 2], setpoint[:, 3]
    ax, ay, az = _body_z(quaternion)
    bx, by, bz = _body_z(setpoint)
    # Shortest arc from the current to the desired thrust axis (world frame), normalised.
    sw = 1.0 + (ax * bx + ay * by + az * bz)
    sx = ay * bz - az * by
    sy = az * bx - ax * bz
    sz = ax * by - ay * bx
    norm = np.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
    degenerate = norm < _PARALLEL_EPS
    inverse_norm = 1.0 / np.where(degenerate, 1.0, norm)
    sw, sx, sy, sz = sw * inverse_norm, sx * inverse_norm, sy * inverse_norm, sz * inverse_norm
    # Reduced setpoint r = s ⊗ q (PX4 qd_red *= q); the full setpoint where the axes are antiparallel.
    rw = sw * w - sx * x - sy * y - sz * z
    rx = sw * x + sx * w + sy * z - sz * y
    ry = sw * y - sx * z + sy * w + sz * x
    rz = sw * z + sx * y - sy * x + sz * w
    if degenerate.any():
        rw, rx, ry, rz = (np.where(degenerate, d, r) for d, r in ((dw, rw), (dx, rx), (dy, ry), (dz, rz)))
    # m = r* ⊗ setpoint is a rotation about the thrust axis: only its w and z parts are nonzero.
    mw = rw * dw + rx * dx + ry * dy + rz * dz
    mz = rw * dz - rx * dy + ry * dx - rz * dw
    flip = np.where(mw < 0.0, -1.0, 1.0)
    mw, mz = np.minimum(mw * flip, 1.0), np.clip(mz * flip, -1.0, 1.0)
    yw = np.cos(yaw_weight * np.arccos(mw))
    yz = np.sin(yaw_weight * np.arcsin(mz))
    # Target t = r ⊗ (yw, 0, 0, yz).
    tw = rw * yw - rz * yz
    tx = rx * yw + ry * yz
    ty = ry * yw - rx * yz
    tz = rz * yw + rw * yz
    # Error e = q* ⊗ t; rate = gain * 2 * sign(e_w) * e_xyz.
    ew = w * tw + x * tx + y * ty + z * tz
    scale = np.where(ew < 0.0, -2.0, 2.0)
    rates = np.empty((quaternion.shape[0], 3))
    rates[:, 0] = (w * tx - x * tw - y * tz + z * ty) * scale
    rates[:, 1] = (w * ty + x * tz - y * tw - z * tx) * scale
    rates[:, 2] = (w * tz - x * ty + y * tx - z * tw) * scale
    rates *= error_gain
    return rates


def inner_loop_step(
    quaternion: np.ndarray,
    body_rates: np.ndarray,
    command: AttitudeTarget,
    loop_state: InnerLoopState,
    dt: float,
    *,
    gains: InnerLoopParams,
    landed: np.ndarray | None = None,
) -> tuple[np.ndarray, InnerLoopState]:
    """One inner-loop update of N vehicles.

    Args:
        quaternion: current attitude, wxyz body->world, shape (N, 4).
        body_rates: current body rates [rad/s; FLU], shape (N, 3).
        command: thrust [N], attitude and rate feed-forward (or a torque) per vehicle. Rows of NaN
            in `command.torque` mean "no direct torque for this agent".
        loop_state: rate-loop memory from the previous call.
        dt: time since the previous call [s].
        gains: inner-loop gains and vehicle constants.
        landed: (N,) bool; the rate integral is held at zero while landed (PX4 does the same).

    Returns:
        Rotor speed commands [rad/s] (N, 4) and the new loop state.
    """
    thrust = np.minimum(np.maximum(command.thrust, gains.min_thrust), gains.max_thrust)
    direct = None if command.torque is None else np.asarray(command.torque, dtype=float)
    direct_rows = None if direct is None else ~np.isnan(direct).any(axis=1)
    if direct is not None and direct_rows is not None and direct_rows.all():
        return _finish(thrust, direct, loop_state.rate_integral, body_rates, gains)
    setpoint = command.quaternion
    norm = np.sqrt(setpoint[:, 0] ** 2 + setpoint[:, 1] ** 2 + setpoint[:, 2] ** 2 + setpoint[:, 3] ** 2)
    setpoint = limit_tilt(setpoint / norm[:, None], gains.max_tilt)
    rate_setpoint = attitude_rate_setpoint(quaternion, setpoint, gains.error_gain, gains.yaw_weight)
    rate_setpoint += command.body_rates
    rate_setpoint = np.minimum(np.maximum(rate_setpoint, -gains.max_rates), gains.max_rates)
    rate_error = rate_setpoint - body_rates
    angular_acceleration = gains.rate_p * rate_error
    angular_acceleration += loop_state.rate_integral
    angular_acceleration -= gains.rate_d * ((body_rates - loop_state.previous_rates) * (1.0 / dt))
    torque = gains.inertia * angular_acceleration
    # Anti-windup (PX4 RateControl::updateIntegral): no integration further into saturation.
    windup_error = rate_error
    if loop_state.saturated_positive.any() or loop_state.saturated_negative.any():
        windup_error = np.where(loop_state.saturated_positive, np.minimum(windup_error, 0.0), windup_error)
        windup_error = np.where(loop_state.saturated_negative, np.maximum(windup_error, 0.0), windup_error)
    fade = windup_error * (1.0 / INTEGRAL_FADE_RATE_RAD_S)
    fade = np.maximum(1.0 - fade * fade, 0.0)
    integral = loop_state.rate_integral + fade * gains.rate_i * windup_error * dt
    integral = np.minimum(np.maximum(integral, -gains.integral_limit), gains.integral_limit)
    if landed is not None and landed.any():
        integral[landed] = 0.0
    if direct is not None and direct_rows is not None:
        torque = np.where(direct_rows[:, None], direct, torque)
        integral = np.where(direct_rows[:, None], loop_state.rate_integral, integral)
    return _finish(thrust, torque, integral, body_rates, gains)


def _finish(
    thrust: np.ndarray, torque: np.ndarray, integral: np.ndarray, body_rates: np.ndarray, gains: InnerLoopParams
) -> tuple[np.ndarray, InnerLoopState]:
    """Mix thrust and torque into rotor speed commands and package the loop state."""
    mixed = mix(thrust, torque, gains.mixer)
    rotor_speed_command = np.sqrt(mixed.rotor_thrusts * gains.mixer.inverse_motor_constant)
    new_state = InnerLoopState(
        rate_integral=integral,
        previous_rates=body_rates,
        saturated_positive=mixed.saturated_positive,
        saturated_negative=mixed.saturated_negative,
    )
    return rotor_speed_command, new_state
