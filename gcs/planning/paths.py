"""Geometric paths turned into timed references: spatial-arc corner smoothing and a padded path bank.

Corner smoothing (APF-3D, DESIGN §4): for a corner B between A and C, put D on BA and E on
BC at s = f min(|BA|, |BC|) from B; with beta the half-angle of the corner and F the
midpoint of DE, l = |BF| / cos(beta) (= s), the arc has radius R = l sin(beta) cos(beta),
centre F, and meets BA and BC tangentially at G and H with |BG| = |BH| = l cos^2(beta).

Timing: the smoothed polyline is traversed rest-to-rest along its arc length at the cruise
speed, slowed where the curvature needs it (v^2 / R <= lateral limit) and ramped at the
tangential acceleration limit, so straight parts are flown at constant speed and each arc
at a constant angular rate v / R. Positions,
velocities and accelerations are tabulated on a fixed time step and stored padded for N
agents (`PathBank`), so sampling all agents is one vectorized interpolation.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from gcs.types import TrajectorySample

ARC_POINTS = 16
"""Points per smoothed corner arc [-]."""
TABLE_DT_S = 0.01
"""Time step of the tabulated references [s]."""
_PROFILE_DS_M = 0.02
"""Arc-length step of the speed profile [m]."""
_MIN_CORNER_RAD = 1e-3
"""Corners straighter than this deviation from a straight line [rad] are not smoothed."""


def smooth_corners(points: np.ndarray, fraction: float) -> np.ndarray:
    """Replace every interior corner of the polyline (P, 3) [m] by a tangent spatial arc (DESIGN §4, APF-3D)."""
    if points.shape[0] < 3 or fraction <= 0.0:
        return points.copy()
    out = [points[0]]
    for index in range(1, points.shape[0] - 1):
        A, B, C = out[-1], points[index], points[index + 1]
        to_a, to_c = A - B, C - B
        la, lc = float(np.linalg.norm(to_a)), float(np.linalg.norm(to_c))
        if la < 1e-9 or lc < 1e-9:
            continue
        ua, uc = to_a / la, to_c / lc
        angle = float(np.arccos(np.clip(ua @ uc, -1.0, 1.0)))  # full corner angle ABC
        if np.pi - angle < _MIN_CORNER_RAD or angle < _MIN_CORNER_RAD:
            out.append(B)
            continue
        beta = 0.5 * angle
        l = fraction * min(la, lc)  # |BD| = |BE| = l, and l = |BF| / cos(beta)
        F = B + 0.5 * l * (ua + uc)  # midpoint of DE: the arc centre
        radius = l * np.sin(beta) * np.cos(beta)
        G, H = B + l * np.cos(beta) ** 2 * ua, B + l * np.cos(beta) ** 2 * uc
        u, w = (G - F) / radius, (H - F) / radius
        sweep = float(np.arccos(np.clip(u @ w, -1.0, 1.0)))
        normal = w - (u @ w) * u
        normal /= max(float(np.linalg.norm(normal)), 1e-12)
        theta = np.linspace(0.0, sweep, ARC_POINTS)
        out.extend(F + radius * (np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * normal))
    out.append(points[-1])
    return np.array(out)


def _speed_profile(arc: np.ndarray, curvature: np.ndarray, speed: float, acceleration: float,
                   lateral_acceleration: float) -> np.ndarray:  # fmt: skip
    """Rest-to-rest speed [m/s] at the arc-length samples (S,): the cruise speed, v^2 kappa <= a_lat
    on curves (constant speed, so constant angular rate, on each arc), and |dv/dt| <= a along s
    (forward and backward passes of v^2 <= v_prev^2 + 2 a ds)."""
    limit = np.minimum(speed, np.sqrt(lateral_acceleration / np.maximum(curvature, 1e-9)))
    limit[0] = limit[-1] = 0.0
    ds = np.diff(arc)
    for order in (range(1, arc.size), range(arc.size - 2, -1, -1)):
        for i in order:
            j = i - 1 if order.step == 1 else i + 1
            limit[i] = min(limit[i], np.sqrt(limit[j] ** 2 + 2.0 * acceleration * ds[min(i, j)]))
    return limit


def time_path(
    points: np.ndarray, speed_m_s: float, acceleration_m_s2: float, lateral_acceleration_m_s2: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Tabulate a rest-to-rest traversal of the polyline (P, 3) at TABLE_DT_S.

    Args:
        points: the (smoothed) polyline [m].
        speed_m_s: cruise speed [m/s].
        acceleration_m_s2: tangential acceleration limit [m/s^2].
        lateral_acceleration_m_s2: centripetal limit v^2 / R [m/s^2]; default = acceleration_m_s2.

    Returns:
        (position, velocity, acceleration) arrays (K, 3) [m, m/s, m/s^2] and the duration [s].
    """
    lateral = acceleration_m_s2 if lateral_acceleration_m_s2 is None else lateral_acceleration_m_s2
    segment = np.linalg.norm(np.diff(points, axis=0), axis=1)
    points = points[np.concatenate([[True], segment > 1e-9])]
    if points.shape[0] < 2:
        still = np.repeat(points[:1], 2, axis=0)
        return still, np.zeros_like(still), np.zeros_like(still), 0.0
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    samples = max(int(np.ceil(arc[-1] / _PROFILE_DS_M)) + 1, 4)
    s = np.linspace(0.0, arc[-1], samples)
    # A C2 cubic spline through dense samples of the polyline: the arc chords' kinks become smooth curvature.
    curve = CubicSpline(s, np.stack([np.interp(s, arc, points[:, axis]) for axis in range(3)], axis=1))
    curvature = np.linalg.norm(curve(s, 2), axis=1)
    v = _speed_profile(s, curvature, speed_m_s, acceleration_m_s2, lateral)
    mean_v = np.maximum(0.5 * (v[1:] + v[:-1]), 1e-6)
    times = np.concatenate([[0.0], np.cumsum(np.diff(s) / mean_v)])
    total = float(times[-1])
    t = np.arange(0.0, total + TABLE_DT_S, TABLE_DT_S)
    s_of_t = np.interp(t, times, s)
    s_dot = np.interp(s_of_t, s, v)
    s_ddot = np.gradient(s_dot, TABLE_DT_S)
    position = curve(s_of_t)
    velocity = s_dot[:, None] * curve(s_of_t, 1)
    acceleration = s_ddot[:, None] * curve(s_of_t, 1) + (s_dot**2)[:, None] * curve(s_of_t, 2)
    return position, velocity, acceleration, total


class PathBank:
    """Tabulated references of N agents, each starting at its own time, padded to one length."""

    def __init__(self, positions: np.ndarray) -> None:
        n = positions.shape[0]
        self._p = positions[:, None, :].repeat(2, axis=1).astype(float)
        self._v = np.zeros_like(self._p)
        self._a = np.zeros_like(self._p)
        self._start = np.zeros(n)
        self._length = np.full(n, 2)
        self.yaw = np.zeros(n)

    def set(self, agent: int, table: tuple[np.ndarray, np.ndarray, np.ndarray], start_time_s: float) -> None:
        """Replace one agent's table (three (K, 3) arrays at TABLE_DT_S) starting at `start_time_s`."""
        p, v, a = table
        k = p.shape[0]
        if k > self._p.shape[1]:
            grow = ((0, 0), (0, k - self._p.shape[1]), (0, 0))
            self._p = np.pad(self._p, grow, mode="edge")  # hold the last position
            self._v, self._a = np.pad(self._v, grow), np.pad(self._a, grow)  # at rest after the end
        self._p[agent, :k], self._p[agent, k:] = p, p[-1]
        self._v[agent, :k], self._v[agent, k:] = v, 0.0
        self._a[agent, :k], self._a[agent, k:] = a, 0.0
        self._start[agent], self._length[agent] = start_time_s, k

    def end_time_s(self) -> np.ndarray:
        return self._start + (self._length - 1) * TABLE_DT_S

    def positions(self, t: np.ndarray) -> np.ndarray:
        """Positions (T, N, 3) [m] at times t (T,)."""
        return np.stack([self.sample(float(x)).position for x in np.atleast_1d(t)])

    def sample(self, time_s: float) -> TrajectorySample:
        """All agents at one time, linear interpolation in the tables; before the start and after the end, hold."""
        n = self._p.shape[0]
        u = np.clip((time_s - self._start) / TABLE_DT_S, 0.0, self._length - 1.0)
        k = np.minimum(np.floor(u).astype(int), self._length - 2)
        w = (u - k)[:, None]
        rows = np.arange(n)

        def at(table: np.ndarray) -> np.ndarray:
            return (1.0 - w) * table[rows, k] + w * table[rows, k + 1]

        moving = ((time_s >= self._start) & (time_s <= self.end_time_s()))[:, None]
        return TrajectorySample(
            position=at(self._p),
            velocity=np.where(moving, at(self._v), 0.0),
            acceleration=np.where(moving, at(self._a), 0.0),
            yaw=self.yaw.copy(),
        )
