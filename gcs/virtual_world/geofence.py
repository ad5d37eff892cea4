"""Regions of the world: axis-aligned boxes (map bounds, start/goal areas) and the geofence.

The geofence is where agents may fly: an axis-aligned box, or a polygon in the x-y plane
(vertices in order, either orientation) extruded between two heights. Queries are
vectorized over points (M, 3) [m; ENU world]; a rejected point gets a reason a user can
act on ("goal (25.0, 0.0, 1.5) is outside the geofence: x above 20.0 m").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

_MIN_POLYGON_AREA_M2 = 1e-6
"""Smallest accepted polygon area [m^2]: below it the vertices are (nearly) collinear."""


def _vector3(values: np.ndarray | tuple[float, ...] | list[float], name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be three finite numbers [m], got {values!r}")
    return array


def _format_point(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(v):.1f}" for v in point) + ")"


@dataclass(frozen=True, slots=True)
class AxisAlignedBox:
    """A box with faces along the world axes.

    Attributes:
        min_m: lower corner [m; ENU], shape (3,).
        max_m: upper corner [m; ENU], shape (3,), strictly above min_m on every axis.
    """

    min_m: np.ndarray
    max_m: np.ndarray

    def __post_init__(self) -> None:
        low, high = _vector3(self.min_m, "box min_m"), _vector3(self.max_m, "box max_m")
        if np.any(high <= low):
            raise ValueError(f"box max_m {high.tolist()} must be above min_m {low.tolist()} on every axis")
        object.__setattr__(self, "min_m", low)
        object.__setattr__(self, "max_m", high)

    @property
    def size_m(self) -> np.ndarray:
        return self.max_m - self.min_m

    @property
    def center_m(self) -> np.ndarray:
        return 0.5 * (self.min_m + self.max_m)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Points (M, 3) [m] inside or on the box -> bool (M,)."""
        points = np.atleast_2d(points)
        return np.all((points >= self.min_m) & (points <= self.max_m), axis=1)

    def contains_box(self, other: AxisAlignedBox) -> bool:
        return bool(np.all(other.min_m >= self.min_m) and np.all(other.max_m <= self.max_m))


@dataclass(frozen=True, slots=True)
class Geofence:
    """Flyable volume: a box, or an x-y polygon between z_min_m and z_max_m.

    Attributes:
        kind: "box" or "polygon".
        vertices_xy_m: polygon vertices in order [m; ENU], shape (V, 2), V >= 3 (for a box
            its four corners, counter-clockwise).
        z_min_m: floor [m].
        z_max_m: ceiling [m], > z_min_m.
    """

    kind: Literal["box", "polygon"]
    vertices_xy_m: np.ndarray
    z_min_m: float
    z_max_m: float

    def __post_init__(self) -> None:
        vertices = np.asarray(self.vertices_xy_m, dtype=float)
        if vertices.ndim != 2 or vertices.shape[1] != 2 or vertices.shape[0] < 3:
            raise ValueError(f"geofence polygon needs at least 3 (x, y) vertices, got shape {vertices.shape}")
        if not np.all(np.isfinite(vertices)) or not (np.isfinite(self.z_min_m) and np.isfinite(self.z_max_m)):
            raise ValueError("geofence vertices and heights must be finite")
        if self.z_max_m <= self.z_min_m:
            raise ValueError(f"geofence z_max_m {self.z_max_m} must be above z_min_m {self.z_min_m}")
        nxt = np.roll(vertices, -1, axis=0)
        area = 0.5 * abs(float(np.sum(vertices[:, 0] * nxt[:, 1] - nxt[:, 0] * vertices[:, 1])))
        if _self_intersects(vertices):
            raise ValueError("geofence polygon edges cross each other; list the vertices in order around the boundary")
        if area < _MIN_POLYGON_AREA_M2:
            raise ValueError("geofence polygon has no area (collinear or repeated vertices)")
        object.__setattr__(self, "vertices_xy_m", vertices)
        object.__setattr__(self, "z_min_m", float(self.z_min_m))
        object.__setattr__(self, "z_max_m", float(self.z_max_m))

    @staticmethod
    def box(min_m: np.ndarray | tuple[float, ...], max_m: np.ndarray | tuple[float, ...]) -> Geofence:
        """An axis-aligned box geofence from its corners [m]."""
        region = AxisAlignedBox(np.asarray(min_m, dtype=float), np.asarray(max_m, dtype=float))
        (x0, y0, z0), (x1, y1, z1) = region.min_m, region.max_m
        corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        return Geofence("box", corners, float(z0), float(z1))

    @staticmethod
    def polygon(vertices_xy_m: np.ndarray | list[tuple[float, float]], z_min_m: float, z_max_m: float) -> Geofence:
        """A polygon prism geofence: vertices (V, 2) [m] in order, heights [m]."""
        return Geofence("polygon", np.asarray(vertices_xy_m, dtype=float), z_min_m, z_max_m)

    @property
    def bounding_box(self) -> AxisAlignedBox:
        low, high = self.vertices_xy_m.min(axis=0), self.vertices_xy_m.max(axis=0)
        return AxisAlignedBox(np.append(low, self.z_min_m), np.append(high, self.z_max_m))

    def _inside_xy(self, xy: np.ndarray) -> np.ndarray:
        """Crossing-number point-in-polygon test, (M, 2) -> bool (M,), vectorized over M x V."""
        if self.kind == "box":
            box = self.bounding_box
            return np.all((xy >= box.min_m[:2]) & (xy <= box.max_m[:2]), axis=1)
        a = self.vertices_xy_m
        b = np.roll(a, -1, axis=0)
        x, y = xy[:, 0:1], xy[:, 1:2]
        straddles = (a[:, 1] > y) != (b[:, 1] > y)
        dy = np.where(b[:, 1] == a[:, 1], 1.0, b[:, 1] - a[:, 1])
        x_cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / dy
        crossings = np.count_nonzero(straddles & (x < x_cross), axis=1)
        return crossings % 2 == 1

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Points (M, 3) [m; ENU] inside or on the geofence -> bool (M,)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        z = points[:, 2]
        return (z >= self.z_min_m) & (z <= self.z_max_m) & self._inside_xy(points[:, :2])

    def margin_m(self, points: np.ndarray) -> np.ndarray:
        """Euclidean distance [m] from points (M, 3) to the fence boundary: > 0 inside, < 0 outside."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        a = self.vertices_xy_m
        edge = np.roll(a, -1, axis=0) - a
        rel = points[:, None, :2] - a
        t = np.clip(np.sum(rel * edge, axis=-1) / np.sum(edge * edge, axis=-1), 0.0, 1.0)
        to_edge = np.linalg.norm(rel - t[..., None] * edge, axis=-1).min(axis=1)
        planar = np.where(self._inside_xy(points[:, :2]), -to_edge, to_edge)
        vertical = np.abs(points[:, 2] - 0.5 * (self.z_min_m + self.z_max_m)) - 0.5 * (self.z_max_m - self.z_min_m)
        outside = np.hypot(np.maximum(planar, 0.0), np.maximum(vertical, 0.0))
        return -(outside + np.minimum(np.maximum(planar, vertical), 0.0))

    def violations(self, point: np.ndarray) -> list[str]:
        """Why one point (3,) [m] is outside, e.g. ["x above 20.0 m"]; empty if it is inside."""
        point = _vector3(point, "point")
        reasons = []
        if self.kind == "box":
            box = self.bounding_box
            axes = ("x", "y")
            for axis in range(2):
                if point[axis] < box.min_m[axis]:
                    reasons.append(f"{axes[axis]} below {box.min_m[axis]:.1f} m")
                elif point[axis] > box.max_m[axis]:
                    reasons.append(f"{axes[axis]} above {box.max_m[axis]:.1f} m")
        elif not bool(self._inside_xy(point[None, :2])[0]):
            reasons.append(f"(x, y) = ({point[0]:.1f}, {point[1]:.1f}) is outside the geofence polygon")
        if point[2] < self.z_min_m:
            reasons.append(f"z below {self.z_min_m:.1f} m")
        elif point[2] > self.z_max_m:
            reasons.append(f"z above {self.z_max_m:.1f} m")
        return reasons

    def rejection_reason(self, point: np.ndarray, label: str = "point") -> str | None:
        """A sentence naming the point and why it is outside, or None if it is inside.

        Example: "goal (25.0, 0.0, 1.5) is outside the geofence: x above 20.0 m".
        """
        reasons = self.violations(point)
        if not reasons:
            return None
        return f"{label} {_format_point(np.asarray(point, dtype=float))} is outside the geofence: {'; '.join(reasons)}"


def _self_intersects(vertices: np.ndarray) -> bool:
    """True if two non-adjacent edges of the closed polygon properly cross, O(V^2) vectorized."""
    count = vertices.shape[0]
    a, b = vertices, np.roll(vertices, -1, axis=0)

    def orientation(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.sign(
            (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
        )

    p1, q1 = a[:, None, :], b[:, None, :]
    p2, q2 = a[None, :, :], b[None, :, :]
    crosses = (orientation(p1, q1, p2) * orientation(p1, q1, q2) < 0) & (
        orientation(p2, q2, p1) * orientation(p2, q2, q1) < 0
    )
    index = np.arange(count)
    gap = np.abs(index[:, None] - index[None, :])
    adjacent = (gap <= 1) | (gap == count - 1)
    return bool(np.any(crosses & ~adjacent))
