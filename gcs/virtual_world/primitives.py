"""Obstacle primitives stored as arrays, one row per obstacle, with exact analytic geometry.

Three kinds: vertical capped cylinders (pillars), boxes (optionally turned about z by a
yaw angle) and spheres. Every query broadcasts a batch of points against every obstacle
of a kind and returns (M, K) arrays: M points, K obstacles. Frame: ENU world [m].

Signed distances are exact (negative inside, zero on the surface); the capped-cylinder and
box formulas are the standard exact SDFs (I. Quilez, "distance functions", 2D/3D box and
capped cylinder). Ray hits use interval (slab) intersection: a ray meets a convex solid on
one parameter interval [t_enter, t_exit], the intersection of the intervals of the shapes
it is built from (Kay & Kajiya 1986 for the box slabs).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_PARALLEL_EPS = 1e-12
"""|direction component| below which a ray counts as parallel to a slab or axis [-]."""


def _as_rows(values: np.ndarray | list[float] | float, width: int | None, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    array = array.reshape(-1) if width is None else array.reshape(-1, width)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _check_count(name: str, count: int, **arrays: np.ndarray) -> None:
    for field_name, array in arrays.items():
        if array.shape[0] != count:
            raise ValueError(f"{name}: {field_name} has {array.shape[0]} rows, expected {count}")


def _slab(
    origin: np.ndarray, direction: np.ndarray, low: np.ndarray, high: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter interval inside low <= origin + t direction <= high, all arrays broadcast.

    A ray parallel to the slab gives (-inf, inf) if it starts inside it, else an empty
    interval (inf, -inf).
    """
    parallel = np.abs(direction) < _PARALLEL_EPS
    safe = np.where(parallel, 1.0, direction)
    t1 = (low - origin) / safe
    t2 = (high - origin) / safe
    inside = (origin >= low) & (origin <= high)
    t_low = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_high = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return t_low, t_high


def _first_hit(t_enter: np.ndarray, t_exit: np.ndarray) -> np.ndarray:
    """Distance along the ray to the first surface point at t >= 0 (0 if it starts inside); inf if none."""
    hit = (t_enter <= t_exit) & (t_exit >= 0.0)
    return np.where(hit, np.maximum(t_enter, 0.0), np.inf)


def _quadratic_interval(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval where a t^2 + b t + c <= 0 for a > 0; empty (inf, -inf) when there is no real root."""
    disc = b * b - 4.0 * a * c
    real = disc >= 0.0
    root = np.sqrt(np.where(real, disc, 0.0))
    safe_a = np.where(a > 0.0, a, 1.0)
    t1 = (-b - root) / (2.0 * safe_a)
    t2 = (-b + root) / (2.0 * safe_a)
    return np.where(real, t1, np.inf), np.where(real, t2, -np.inf)


def _may_hit_disc(origins: np.ndarray, directions: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Broad phase, (M, K) bool: the ray's forward half-line meets the ball (or, for 2D centres,
    the infinite vertical cylinder) of radius radii around centers (K, D), D = 2 or 3.

    The line misses if the quadratic |w + t d|^2 = r^2 (w = origin - centre) has no real root;
    a ray starting outside (c > 0) and not approaching the centre (b >= 0) has both roots <= 0.
    """
    dims = centers.shape[1]
    b = np.zeros((origins.shape[0], centers.shape[0]))
    c = -(radii**2) + np.zeros_like(b)
    for axis in range(dims):
        w = origins[:, axis : axis + 1] - centers[:, axis]
        b += w * directions[:, axis : axis + 1]
        c += w * w
    a = np.sum(directions[:, :dims] ** 2, axis=1, keepdims=True)
    return (b * b - a * c >= 0.0) & ((c <= 0.0) | (b < 0.0))


def _narrow_phase(mask: np.ndarray, exact: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
    """(M, K) hit distances: exact(ray_index, obstacle_index) on the pairs the broad phase kept, inf elsewhere."""
    out = np.full(mask.shape, np.inf)
    rays, obstacles = np.nonzero(mask)
    if rays.size:
        out[rays, obstacles] = exact(rays, obstacles)
    return out


@dataclass(frozen=True, slots=True)
class Cylinders:
    """K vertical capped cylinders (pillars).

    Attributes:
        center_xy_m: axis position [m; ENU], shape (K, 2).
        radius_m: radius [m], > 0, shape (K,).
        z_min_m: bottom cap height [m], shape (K,).
        z_max_m: top cap height [m], > z_min_m, shape (K,).
    """

    center_xy_m: np.ndarray
    radius_m: np.ndarray
    z_min_m: np.ndarray
    z_max_m: np.ndarray

    def __post_init__(self) -> None:
        center = _as_rows(self.center_xy_m, 2, "cylinder center_xy_m")
        radius = _as_rows(self.radius_m, None, "cylinder radius_m")
        z_min = _as_rows(self.z_min_m, None, "cylinder z_min_m")
        z_max = _as_rows(self.z_max_m, None, "cylinder z_max_m")
        _check_count("cylinders", center.shape[0], radius_m=radius, z_min_m=z_min, z_max_m=z_max)
        if np.any(radius <= 0.0):
            raise ValueError("cylinder radius_m must be > 0")
        if np.any(z_max <= z_min):
            raise ValueError("cylinder z_max_m must be above z_min_m")
        for name, value in (("center_xy_m", center), ("radius_m", radius), ("z_min_m", z_min), ("z_max_m", z_max)):
            object.__setattr__(self, name, value)

    @staticmethod
    def empty() -> Cylinders:
        return Cylinders(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0))

    @property
    def count(self) -> int:
        return int(self.radius_m.shape[0])

    def take(self, index: np.ndarray) -> Cylinders:
        """The obstacles at `index` (any integer array), as a new set."""
        return Cylinders(self.center_xy_m[index], self.radius_m[index], self.z_min_m[index], self.z_max_m[index])

    def bounding_boxes(self) -> np.ndarray:
        """Axis-aligned bounding boxes [m], shape (K, 2, 3): [:, 0] min corner, [:, 1] max corner."""
        low = np.column_stack([self.center_xy_m - self.radius_m[:, None], self.z_min_m])
        high = np.column_stack([self.center_xy_m + self.radius_m[:, None], self.z_max_m])
        return np.stack([low, high], axis=1)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance [m] from points (M, 3) to each cylinder, shape (M, K)."""
        p = points[:, None, :]
        radial = np.hypot(p[..., 0] - self.center_xy_m[:, 0], p[..., 1] - self.center_xy_m[:, 1]) - self.radius_m
        z_mid = 0.5 * (self.z_min_m + self.z_max_m)
        axial = np.abs(p[..., 2] - z_mid) - 0.5 * (self.z_max_m - self.z_min_m)
        outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
        return outside + np.minimum(np.maximum(radial, axial), 0.0)

    def closest_points(self, points: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Closest surface point [m] of cylinder index[m] to points[m]; shapes (M, 3), (M,) -> (M, 3)."""
        center, radius = self.center_xy_m[index], self.radius_m[index]
        z_min, z_max = self.z_min_m[index], self.z_max_m[index]
        offset = points[:, :2] - center
        rho = np.hypot(offset[:, 0], offset[:, 1])
        on_axis = rho < _PARALLEL_EPS
        unit = np.where(on_axis[:, None], np.array([1.0, 0.0]), offset / np.where(on_axis, 1.0, rho)[:, None])
        z = points[:, 2]
        z_mid = 0.5 * (z_min + z_max)
        radial = rho - radius
        axial = np.abs(z - z_mid) - 0.5 * (z_max - z_min)
        inside = (radial <= 0.0) & (axial <= 0.0)
        # Outside: clamp in the (rho, z) half-plane where the cylinder is a rectangle.
        new_rho = np.minimum(rho, radius)
        new_z = np.clip(z, z_min, z_max)
        # Inside: push to the nearest face (side wall or the nearer cap).
        to_wall = inside & (radial >= axial)
        to_cap = inside & ~to_wall
        new_rho = np.where(to_wall, radius, new_rho)
        new_z = np.where(to_cap, np.where(z >= z_mid, z_max, z_min), new_z)
        return np.column_stack([center + unit * new_rho[:, None], new_z])

    def ray_distance(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance along rays (M, 3) + t (M, 3) to each cylinder, (M, K); 0 inside, inf on a miss.

        Directions need not be unit; the result is the ray parameter t (a distance [m] for
        unit directions).
        """
        mask = _may_hit_disc(origins, directions, self.center_xy_m, self.radius_m)
        return _narrow_phase(mask, lambda m, k: self._ray_pairs(origins[m], directions[m], k))

    def _ray_pairs(self, o: np.ndarray, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Hit distance of ray i (o[i], d[i]) with cylinder k[i], shapes (P, 3), (P, 3), (P,) -> (P,)."""
        ox, oy = o[:, 0] - self.center_xy_m[k, 0], o[:, 1] - self.center_xy_m[k, 1]
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2.0 * (ox * d[:, 0] + oy * d[:, 1])
        c = ox * ox + oy * oy - self.radius_m[k] ** 2
        t_side_in, t_side_out = _quadratic_interval(a, b, c)
        vertical = a < _PARALLEL_EPS
        t_side_in = np.where(vertical, np.where(c <= 0.0, -np.inf, np.inf), t_side_in)
        t_side_out = np.where(vertical, np.where(c <= 0.0, np.inf, -np.inf), t_side_out)
        t_z_in, t_z_out = _slab(o[:, 2], d[:, 2], self.z_min_m[k], self.z_max_m[k])
        return _first_hit(np.maximum(t_side_in, t_z_in), np.minimum(t_side_out, t_z_out))


@dataclass(frozen=True, slots=True)
class Boxes:
    """K boxes, each axis-aligned in its own frame turned by yaw about the world z axis.

    Attributes:
        center_m: box centre [m; ENU], shape (K, 3).
        half_size_m: half edge lengths along the box's own x, y, z [m], > 0, shape (K, 3).
        yaw_rad: rotation of the box frame about world z [rad; counter-clockwise], shape (K,).
    """

    center_m: np.ndarray
    half_size_m: np.ndarray
    yaw_rad: np.ndarray

    def __post_init__(self) -> None:
        center = _as_rows(self.center_m, 3, "box center_m")
        half = _as_rows(self.half_size_m, 3, "box half_size_m")
        yaw = _as_rows(self.yaw_rad, None, "box yaw_rad")
        _check_count("boxes", center.shape[0], half_size_m=half, yaw_rad=yaw)
        if np.any(half <= 0.0):
            raise ValueError("box half_size_m must be > 0 on every axis")
        for name, value in (("center_m", center), ("half_size_m", half), ("yaw_rad", yaw)):
            object.__setattr__(self, name, value)

    @staticmethod
    def empty() -> Boxes:
        return Boxes(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))

    @property
    def count(self) -> int:
        return int(self.yaw_rad.shape[0])

    def take(self, index: np.ndarray) -> Boxes:
        return Boxes(self.center_m[index], self.half_size_m[index], self.yaw_rad[index])

    def bounding_boxes(self) -> np.ndarray:
        """Axis-aligned bounding boxes [m] of the turned boxes, shape (K, 2, 3)."""
        c, s = np.abs(np.cos(self.yaw_rad)), np.abs(np.sin(self.yaw_rad))
        hx, hy, hz = self.half_size_m.T
        extent = np.column_stack([c * hx + s * hy, s * hx + c * hy, hz])
        return np.stack([self.center_m - extent, self.center_m + extent], axis=1)

    def _to_local(self, vectors: np.ndarray, index: np.ndarray | slice, *, translate: bool) -> np.ndarray:
        """World vectors (..., 3) in the frames of boxes `index` (broadcast on the last-but-one axis)."""
        yaw = self.yaw_rad[index]
        c, s = np.cos(yaw), np.sin(yaw)
        v = vectors - self.center_m[index] if translate else vectors
        return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance [m] from points (M, 3) to each box, shape (M, K)."""
        q = np.abs(self._to_local(points[:, None, :], slice(None), translate=True)) - self.half_size_m
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        return outside + np.minimum(q.max(axis=-1), 0.0)

    def closest_points(self, points: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Closest surface point [m] of box index[m] to points[m]; shapes (M, 3), (M,) -> (M, 3)."""
        local = self._to_local(points, index, translate=True)
        half = self.half_size_m[index]
        q = np.abs(local) - half
        inside = np.all(q <= 0.0, axis=1)
        clamped = np.clip(local, -half, half)
        face = np.argmax(q, axis=1)
        rows = np.arange(points.shape[0])
        sign = np.where(local[rows, face] >= 0.0, 1.0, -1.0)
        pushed = clamped.copy()
        pushed[rows, face] = sign * half[rows, face]
        local_closest = np.where(inside[:, None], pushed, clamped)
        yaw = self.yaw_rad[index]
        c, s = np.cos(yaw), np.sin(yaw)
        x, y = local_closest[:, 0], local_closest[:, 1]
        rotated = np.column_stack([c * x - s * y, s * x + c * y, local_closest[:, 2]])
        return rotated + self.center_m[index]

    def ray_distance(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance along rays to each box, (M, K); 0 inside, inf on a miss (see Cylinders.ray_distance)."""
        bounding_radius = np.linalg.norm(self.half_size_m, axis=1)
        mask = _may_hit_disc(origins, directions, self.center_m, bounding_radius)
        return _narrow_phase(mask, lambda m, k: self._ray_pairs(origins[m], directions[m], k))

    def _ray_pairs(self, o: np.ndarray, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Hit distance of ray i with box k[i], shapes (P, 3), (P, 3), (P,) -> (P,)."""
        local_o = self._to_local(o, k, translate=True)
        local_d = self._to_local(d, k, translate=False)
        t_low, t_high = _slab(local_o, local_d, -self.half_size_m[k], self.half_size_m[k])
        return _first_hit(t_low.max(axis=-1), t_high.min(axis=-1))


@dataclass(frozen=True, slots=True)
class Spheres:
    """K spheres.

    Attributes:
        center_m: centre [m; ENU], shape (K, 3).
        radius_m: radius [m], > 0, shape (K,).
    """

    center_m: np.ndarray
    radius_m: np.ndarray

    def __post_init__(self) -> None:
        center = _as_rows(self.center_m, 3, "sphere center_m")
        radius = _as_rows(self.radius_m, None, "sphere radius_m")
        _check_count("spheres", center.shape[0], radius_m=radius)
        if np.any(radius <= 0.0):
            raise ValueError("sphere radius_m must be > 0")
        object.__setattr__(self, "center_m", center)
        object.__setattr__(self, "radius_m", radius)

    @staticmethod
    def empty() -> Spheres:
        return Spheres(np.zeros((0, 3)), np.zeros(0))

    @property
    def count(self) -> int:
        return int(self.radius_m.shape[0])

    def take(self, index: np.ndarray) -> Spheres:
        return Spheres(self.center_m[index], self.radius_m[index])

    def bounding_boxes(self) -> np.ndarray:
        """Axis-aligned bounding boxes [m], shape (K, 2, 3)."""
        r = self.radius_m[:, None]
        return np.stack([self.center_m - r, self.center_m + r], axis=1)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance [m] from points (M, 3) to each sphere, shape (M, K)."""
        return np.linalg.norm(points[:, None, :] - self.center_m, axis=-1) - self.radius_m

    def closest_points(self, points: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Closest surface point [m] of sphere index[m] to points[m]; shapes (M, 3), (M,) -> (M, 3)."""
        center = self.center_m[index]
        offset = points - center
        norm = np.linalg.norm(offset, axis=1)
        at_centre = norm < _PARALLEL_EPS
        unit = np.where(at_centre[:, None], np.array([0.0, 0.0, 1.0]), offset / np.where(at_centre, 1.0, norm)[:, None])
        return center + unit * self.radius_m[index][:, None]

    def ray_distance(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance along rays to each sphere, (M, K); 0 inside, inf on a miss (see Cylinders.ray_distance)."""
        mask = _may_hit_disc(origins, directions, self.center_m, self.radius_m)
        return _narrow_phase(mask, lambda m, k: self._ray_pairs(origins[m], directions[m], k))

    def _ray_pairs(self, o: np.ndarray, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Hit distance of ray i with sphere k[i], shapes (P, 3), (P, 3), (P,) -> (P,)."""
        w = o - self.center_m[k]
        t_in, t_out = _quadratic_interval(
            np.sum(d * d, axis=1), 2.0 * np.sum(w * d, axis=1), np.sum(w * w, axis=1) - self.radius_m[k] ** 2
        )
        return _first_hit(t_in, t_out)
