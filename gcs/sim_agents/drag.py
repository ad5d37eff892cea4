"""The one linear drag model -R D R^T v: the drag effect, RPT's compensation, the gap tool, the MAVLink feed-forward.

D = diag(d_x, d_y, d_z) is the mass-normalised drag [1/s] in the body frame (DESIGN §7; Gestelt
eq. 4 with d_z = 0: the rotors' in-plane drag). Its size at a rotor speed w follows from the
per-rotor plugin drag F = -k_drag w V_perp (Gestelt eq. 12) summed over the rotors:
d = 4 k_drag w / m.
"""

from __future__ import annotations

import numpy as np

from gcs.vehicle import ROTOR_COUNT


def rotor_drag_acceleration(rotation: np.ndarray, drag_1_s: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """a_drag = -R D R^T v [m/s^2; ENU], shape (N, 3).

    Args:
        rotation: attitude body->world, shape (N, 3, 3).
        drag_1_s: (d_x, d_y, d_z) [1/s], shape (N, 3); or (d_x, d_y), shape (N, 2), for drag in the
            rotor plane only (d_z = 0).
        velocity: velocity relative to the air [m/s; ENU], shape (N, 3).
    """
    body = np.einsum("nji,nj->ni", rotation, velocity)  # R^T v
    axes = np.shape(drag_1_s)[-1]
    body[:, :axes] *= drag_1_s
    body[:, axes:] = 0.0
    return -np.einsum("nij,nj->ni", rotation, body)


def rotor_drag_coefficient_1_s(
    rotor_drag_coefficient: np.ndarray | float, rotor_speed_rad_s: np.ndarray | float, mass_kg: np.ndarray | float
) -> np.ndarray:
    """Mass-normalised linear rotor drag d = 4 k_drag w / m [1/s] of k_drag [N s^2/(m rad)] at w [rad/s]."""
    return np.asarray(ROTOR_COUNT * rotor_drag_coefficient * rotor_speed_rad_s / mass_kg)
