"""ENU/FLU <-> NED/FRD conversions: the only place in the project that converts frames (DESIGN §1).

Our world frame is ENU (x east, y north, z up) and our body frame FLU (x forward, y left,
z up); PX4 and MAVLink use NED (x north, y east, z down) and FRD (x forward, y right,
z down). Every function is vectorized over leading axes: vectors are (..., 3),
quaternions (..., 4) scalar-first (w, x, y, z) body->world, angles (...,).

Each map is its own inverse (a rotation by pi), so `ned_to_enu` and `enu_to_ned` are the
same permutation; they are kept as two names so call sites read in the direction they mean.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.geometry import euler_from_quat, quat_from_euler, quat_multiply

_SQRT_HALF = math.sqrt(0.5)
_Q_WORLD_NED_FROM_ENU = np.array([0.0, _SQRT_HALF, _SQRT_HALF, 0.0])
"""Rotation by pi about (1, 1, 0)/sqrt(2): maps ENU coordinates to NED ones."""
_Q_BODY_FLU_FROM_FRD = np.array([0.0, 1.0, 0.0, 0.0])
"""Rotation by pi about body x: maps FRD coordinates to FLU ones."""


def enu_to_ned(vector_enu: np.ndarray) -> np.ndarray:
    """Position, velocity or acceleration [any unit] (..., 3) from ENU to NED: (x, y, z) -> (y, x, -z)."""
    v = np.asarray(vector_enu, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(vector_ned: np.ndarray) -> np.ndarray:
    """Vector (..., 3) from NED to ENU: (n, e, d) -> (e, n, -d)."""
    return enu_to_ned(vector_ned)


def flu_to_frd(vector_flu: np.ndarray) -> np.ndarray:
    """Body vector (body rates [rad/s], body velocity, ...) (..., 3) from FLU to FRD: (x, -y, -z)."""
    v = np.asarray(vector_flu, dtype=float)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def frd_to_flu(vector_frd: np.ndarray) -> np.ndarray:
    """Body vector (..., 3) from FRD to FLU."""
    return flu_to_frd(vector_frd)


def _canonical(q: np.ndarray) -> np.ndarray:
    """q with w >= 0 (q and -q are the same rotation; one sign makes outputs comparable)."""
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_enu_flu_to_ned_frd(q_enu_flu: np.ndarray) -> np.ndarray:
    """Attitude wxyz body(FLU)->world(ENU) (..., 4) -> body(FRD)->world(NED), w >= 0.

    R_ned_frd = T_ned_enu R_enu_flu T_flu_frd, with both T rotations by pi.
    """
    q = np.asarray(q_enu_flu, dtype=float)
    left = np.broadcast_to(_Q_WORLD_NED_FROM_ENU, q.shape)
    right = np.broadcast_to(_Q_BODY_FLU_FROM_FRD, q.shape)
    return _canonical(quat_multiply(quat_multiply(left, q), right))


def quat_ned_frd_to_enu_flu(q_ned_frd: np.ndarray) -> np.ndarray:
    """Attitude wxyz body(FRD)->world(NED) (..., 4), as MAVLink sends it, -> body(FLU)->world(ENU), w >= 0."""
    # Both fixed rotations are their own inverse up to sign, so the same product inverts.
    return quat_enu_flu_to_ned_frd(q_ned_frd)


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray:
    """Angle [rad] wrapped to [-pi, pi)."""
    return (np.asarray(angle_rad, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


def yaw_enu_to_ned(yaw_enu_rad: np.ndarray | float) -> np.ndarray:
    """Heading [rad]: ENU (0 = east, counter-clockwise) -> NED (0 = north, clockwise): pi/2 - yaw."""
    return wrap_angle(math.pi / 2.0 - np.asarray(yaw_enu_rad, dtype=float))


def yaw_ned_to_enu(yaw_ned_rad: np.ndarray | float) -> np.ndarray:
    """Heading [rad] NED -> ENU (the same map: pi/2 - yaw)."""
    return yaw_enu_to_ned(yaw_ned_rad)


def yaw_rate_enu_to_ned(yaw_rate_enu_rad_s: np.ndarray | float) -> np.ndarray:
    """Heading rate [rad/s]: the NED heading turns the other way."""
    return -np.asarray(yaw_rate_enu_rad_s, dtype=float)


def yaw_rate_ned_to_enu(yaw_rate_ned_rad_s: np.ndarray | float) -> np.ndarray:
    """Heading rate [rad/s] NED -> ENU."""
    return -np.asarray(yaw_rate_ned_rad_s, dtype=float)


def euler_frd_from_quat_ned(q_ned_frd: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] (..., 3) (ZYX, aerospace) of an FRD->NED quaternion wxyz (..., 4).

    VISION_POSITION_ESTIMATE carries attitude as these angles.
    """
    return euler_from_quat(np.asarray(q_ned_frd, dtype=float))


def quat_ned_from_euler_frd(euler_rad: np.ndarray) -> np.ndarray:
    """FRD->NED quaternion wxyz (..., 4), w >= 0, from roll, pitch, yaw [rad] (..., 3) (ZYX)."""
    e = np.asarray(euler_rad, dtype=float)
    return _canonical(quat_from_euler(e[..., 0], e[..., 1], e[..., 2]))
