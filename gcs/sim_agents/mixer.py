"""Control allocation with PX4-style desaturation (PX4 MultirotorMixer, airmode disabled).

Rotor thrusts come from the inverse of the allocation matrix (Gestelt eq. 10, generalised in
`gcs.vehicle.allocation_matrix`): f = A^-1 [T, tau_x, tau_y, tau_z]. When a rotor saturates:
  1. thrust + roll/pitch are mixed first; collective thrust may only be *reduced* to bring a
     rotor below its maximum (never raised), then roll/pitch authority is scaled back;
  2. yaw is added last and scaled back first (with YAW_HEADROOM above the rotor maximum, as
     PX4 allows), then thrust is reduced again if needed;
so roll/pitch win over yaw and collective thrust is kept wherever the limits allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.vehicle import VehicleParams

YAW_HEADROOM = 1.15
"""Yaw desaturation lets rotor thrust reach this multiple of the maximum before clipping (PX4 mix_yaw) [-]."""
_DIRECTION_EPS = 1e-12
_TORQUE_MATCH_TOLERANCE = 1e-9
"""Relative tolerance when comparing achieved to demanded torque for the saturation flags [-]."""


@dataclass(frozen=True, slots=True)
class MixerResult:
    """Rotor thrusts and the axes the mixer could not serve.

    Attributes:
        rotor_thrusts: [N], shape (N, 4), within each vehicle's rotor limits.
        saturated_positive: (N, 3) bool: roll/pitch/yaw torque got less than demanded (positive side).
        saturated_negative: (N, 3) bool: torque got more than demanded (could not go lower).
    """

    rotor_thrusts: np.ndarray
    saturated_positive: np.ndarray
    saturated_negative: np.ndarray


def _desaturation_gain(direction: np.ndarray, outputs: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """PX4 compute_desaturation_gain: the step k along `direction` (N, 4) that best unsaturates `outputs`, (N, 1)."""
    usable = np.abs(direction) > _DIRECTION_EPS
    safe = np.where(usable, direction, 1.0)
    k_low = np.where(usable & (outputs < low), (low - outputs) / safe, 0.0)
    k_high = np.where(usable & (outputs > high), (high - outputs) / safe, 0.0)
    k_min = np.minimum(np.minimum(k_low, k_high).min(axis=1), 0.0)
    k_max = np.maximum(np.maximum(k_low, k_high).max(axis=1), 0.0)
    return (k_min + k_max)[:, None]


def _minimize_saturation(
    direction: np.ndarray, outputs: np.ndarray, low: np.ndarray, high: np.ndarray, *, reduce_only: bool = False
) -> np.ndarray:
    """PX4 minimize_saturation: move `outputs` along `direction` (two passes, the second halved)."""
    k1 = _desaturation_gain(direction, outputs, low, high)
    skip = k1 > 0.0 if reduce_only else None
    if skip is not None:
        # PX4 skips the whole correction (both passes) where it would raise the thrust.
        k1 = np.where(skip, 0.0, k1)
    outputs = outputs + k1 * direction
    k2 = 0.5 * _desaturation_gain(direction, outputs, low, high)
    if skip is not None:
        k2 = np.where(skip, 0.0, k2)
    return outputs + k2 * direction


@dataclass(frozen=True, slots=True)
class MixerParams:
    """Allocation constants of N vehicles for `mix`, contiguous for the hot path.

    Attributes:
        thrust_column, roll_column, pitch_column, yaw_column: columns of A^-1, rotor thrust per unit
            of collective thrust [-] or of torque [1/m], shape (N, 4).
        roll_arm, pitch_arm, yaw_moment: allocation rows 1-3 [m], shape (N, 4).
        low, high: rotor thrust limits k_t w_min^2, k_t w_max^2 [N], shape (N, 1).
        inverse_motor_constant: 1 / k_t, shape (N, 1).
    """

    thrust_column: np.ndarray
    roll_column: np.ndarray
    pitch_column: np.ndarray
    yaw_column: np.ndarray
    roll_arm: np.ndarray
    pitch_arm: np.ndarray
    yaw_moment: np.ndarray
    low: np.ndarray
    high: np.ndarray
    inverse_motor_constant: np.ndarray

    @staticmethod
    def from_params(params: VehicleParams) -> MixerParams:
        inverse, allocation = params.allocation_inverse, params.allocation
        return MixerParams(
            thrust_column=np.ascontiguousarray(inverse[:, :, 0]),
            roll_column=np.ascontiguousarray(inverse[:, :, 1]),
            pitch_column=np.ascontiguousarray(inverse[:, :, 2]),
            yaw_column=np.ascontiguousarray(inverse[:, :, 3]),
            roll_arm=np.ascontiguousarray(allocation[:, 1]),
            pitch_arm=np.ascontiguousarray(allocation[:, 2]),
            yaw_moment=np.ascontiguousarray(allocation[:, 3]),
            low=(params.motor_constant * params.min_rotor_speed**2)[:, None],
            high=(params.motor_constant * params.max_rotor_speed**2)[:, None],
            inverse_motor_constant=(1.0 / params.motor_constant)[:, None],
        )


def _saturated(outputs: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
    return bool((outputs > high).any() or (outputs < low).any())


def mix(thrust: np.ndarray, torque: np.ndarray, mixer: MixerParams) -> MixerResult:
    """Per-rotor thrusts for a collective thrust and body torque, desaturated PX4-style.

    Args:
        thrust: collective thrust [N], shape (N,).
        torque: body torque [N m; FLU], shape (N, 3).
        mixer: allocation constants (`MixerParams.from_params`).

    Returns:
        `MixerResult` with rotor thrusts in [k_t w_min^2, k_t w_max^2].
    """
    low, high = mixer.low, mixer.high
    thrust_direction = mixer.thrust_column
    roll_pitch = mixer.roll_column * torque[:, 0:1] + mixer.pitch_column * torque[:, 1:2]
    yaw = mixer.yaw_column * torque[:, 2:3]
    outputs = thrust_direction * thrust[:, None] + roll_pitch
    saturated = _saturated(outputs, low, high)
    if saturated:
        outputs = _minimize_saturation(thrust_direction, outputs, low, high, reduce_only=True)
        outputs = _minimize_saturation(roll_pitch, outputs, low, high)
    outputs += yaw
    if _saturated(outputs, low, high):
        saturated = True
        outputs = _minimize_saturation(yaw, outputs, low, YAW_HEADROOM * high)
        outputs = _minimize_saturation(thrust_direction, outputs, low, high, reduce_only=True)
    if not saturated:
        no_flags = np.zeros(torque.shape, dtype=bool)
        return MixerResult(rotor_thrusts=outputs, saturated_positive=no_flags, saturated_negative=no_flags)
    outputs = np.minimum(np.maximum(outputs, low), high)
    achieved = np.empty_like(torque)
    achieved[:, 0] = (mixer.roll_arm * outputs).sum(axis=1)
    achieved[:, 1] = (mixer.pitch_arm * outputs).sum(axis=1)
    achieved[:, 2] = (mixer.yaw_moment * outputs).sum(axis=1)
    tolerance = _TORQUE_MATCH_TOLERANCE * (1.0 + np.abs(torque))
    return MixerResult(
        rotor_thrusts=outputs,
        saturated_positive=achieved < torque - tolerance,
        saturated_negative=achieved > torque + tolerance,
    )
