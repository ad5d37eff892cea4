"""Motor dynamics: a first-order lag of each rotor speed toward its command (DESIGN §2).

Spin-up and spin-down have separate time constants (Crazyflie: 0.0125 s up, 0.025 s
down). The lag is discretised exactly for a command held over the step,
w(t + dt) = w_cmd + (w(t) - w_cmd) exp(-dt / tau), so the step response reaches 63.2 %
of the change after exactly tau whatever the physics rate.
"""

from __future__ import annotations

import numpy as np

from gcs.vehicle import VehicleParams


def lag_decay(time_constant_s: np.ndarray, dt: float) -> np.ndarray:
    """exp(-dt / tau): the fraction of the remaining error a first-order lag keeps after one step."""
    return np.exp(-dt / np.asarray(time_constant_s, dtype=float))


def motor_decays(params: VehicleParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent spin-up and spin-down decay factors exp(-dt/tau), each shape (N, 1) to broadcast over rotors."""
    return lag_decay(params.time_constant_up, dt)[:, None], lag_decay(params.time_constant_down, dt)[:, None]


def clip_rotor_speeds(rotor_speeds: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Rotor speeds (N, 4) [rad/s] clipped to each vehicle's [min, max] rotation velocity."""
    return np.clip(rotor_speeds, params.min_rotor_speed[:, None], params.max_rotor_speed[:, None])


def motor_step(
    rotor_speeds: np.ndarray,
    rotor_speed_command: np.ndarray,
    *,
    decay_up: np.ndarray,
    decay_down: np.ndarray,
    params: VehicleParams,
) -> np.ndarray:
    """Advance rotor speeds one step toward the (clipped) command.

    Args:
        rotor_speeds: current rotor speeds [rad/s], shape (N, 4).
        rotor_speed_command: commanded rotor speeds [rad/s], shape (N, 4); clipped to [min, max].
        decay_up: exp(-dt / tau_up), shape (N, 1) (see `motor_decays`).
        decay_down: exp(-dt / tau_down), shape (N, 1).
        params: vehicle parameters (speed limits).

    Returns:
        New rotor speeds [rad/s], shape (N, 4), within [min, max].
    """
    low, high = params.min_rotor_speed[:, None], params.max_rotor_speed[:, None]
    command = np.minimum(np.maximum(rotor_speed_command, low), high)
    decay = np.where(command > rotor_speeds, decay_up, decay_down)
    # Between two speeds in [low, high] the lag stays in range: no clip needed after it.
    return command + (rotor_speeds - command) * decay
