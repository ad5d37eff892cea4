"""The virtual obstacle world: obstacle arrays, map bounds, geofence, with exact queries.

Physical and virtual agents fly in the same virtual world (DESIGN §5): collision checks and
simulated sensors query it instead of real obstacles. Every query is vectorized over a batch
of points or rays (M, ...) and over the obstacles of each kind; large batches are cut into
chunks so the (M, K) intermediates stay bounded in memory. Frame: ENU world [m].
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from gcs.virtual_world.geofence import AxisAlignedBox, Geofence
from gcs.virtual_world.primitives import Boxes, Cylinders, Spheres

OBSTACLE_KINDS = ("cylinder", "box", "sphere")
"""Names of the obstacle kinds; `NearestObstacle.kind` holds indices into this tuple."""
NO_OBSTACLE = -1
"""Kind and index reported when the world has no obstacles."""

_CHUNK_ELEMENTS = 1 << 20
"""Largest (points x obstacles) block computed at once [elements]; bounds peak memory."""


def _chunks(rows: int, columns: int) -> Iterator[slice]:
    step = max(1, _CHUNK_ELEMENTS // max(columns, 1))
    for start in range(0, rows, step):
        yield slice(start, min(start + step, rows))


def _points(points: np.ndarray) -> np.ndarray:
    array = np.asarray(points, dtype=float)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"points must have shape (M, 3), got {array.shape}")
    return array


@dataclass(frozen=True, slots=True)
class NearestObstacle:
    """The nearest obstacle surface to each of M points.

    Attributes:
        distance_m: signed distance [m] (negative inside), shape (M,); inf without obstacles.
        point_m: closest surface point [m; ENU], shape (M, 3); nan without obstacles.
        kind: index into OBSTACLE_KINDS, shape (M,) int; NO_OBSTACLE without obstacles.
        index: row of that obstacle in its kind's arrays, shape (M,) int.
    """

    distance_m: np.ndarray
    point_m: np.ndarray
    kind: np.ndarray
    index: np.ndarray


@dataclass(frozen=True, slots=True)
class World:
    """Obstacles of three kinds, the mapped volume and the geofence.

    Attributes:
        bounds: volume covered by maps and generators [m; ENU].
        cylinders: vertical pillars.
        boxes: (yaw-turned) boxes.
        spheres: spheres.
        geofence: where agents may fly; defaults to `bounds`.
        start_region: optional area agents start in (demo scenarios), inside `bounds`.
        goal_region: optional area agents are sent to, inside `bounds`.
        name: world name (file stem for shipped worlds).
        description: one line for humans.
    """

    bounds: AxisAlignedBox
    cylinders: Cylinders = field(default_factory=Cylinders.empty)
    boxes: Boxes = field(default_factory=Boxes.empty)
    spheres: Spheres = field(default_factory=Spheres.empty)
    geofence: Geofence = field(default=None)  # type: ignore[assignment]  # filled in __post_init__
    start_region: AxisAlignedBox | None = None
    goal_region: AxisAlignedBox | None = None
    name: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if self.geofence is None:
            object.__setattr__(self, "geofence", Geofence.box(self.bounds.min_m, self.bounds.max_m))
        for label, region in (("start_region", self.start_region), ("goal_region", self.goal_region)):
            if region is not None and not self.bounds.contains_box(region):
                raise ValueError(f"{label} {region.min_m.tolist()}..{region.max_m.tolist()} is not inside the bounds")

    @property
    def obstacle_count(self) -> int:
        return self.cylinders.count + self.boxes.count + self.spheres.count

    def _kinds(self) -> tuple[Cylinders | Boxes | Spheres, ...]:
        return (self.cylinders, self.boxes, self.spheres)

    def obstacle_bounding_boxes(self) -> np.ndarray:
        """Axis-aligned bounding boxes of all obstacles [m], shape (K, 2, 3), kinds in OBSTACLE_KINDS order."""
        return np.concatenate([kind.bounding_boxes() for kind in self._kinds()], axis=0)

    def _reduce(
        self, rows: int, per_kind: Callable[[Cylinders | Boxes | Spheres, slice], np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Minimum over all obstacles of per_kind(kind, chunk) -> (M, K): (value, kind, index)."""
        best = np.full(rows, np.inf)
        best_kind = np.full(rows, NO_OBSTACLE, dtype=np.int64)
        best_index = np.full(rows, NO_OBSTACLE, dtype=np.int64)
        for kind_id, kind in enumerate(self._kinds()):
            if kind.count == 0:
                continue
            for chunk in _chunks(rows, kind.count):
                values = per_kind(kind, chunk)
                index = np.argmin(values, axis=1)
                value = np.take_along_axis(values, index[:, None], axis=1)[:, 0]
                better = value < best[chunk]
                best[chunk] = np.where(better, value, best[chunk])
                best_kind[chunk] = np.where(better, kind_id, best_kind[chunk])
                best_index[chunk] = np.where(better, index, best_index[chunk])
        return best, best_kind, best_index

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance [m] from points (M, 3) [m; ENU] to the nearest obstacle, shape (M,).

        Negative inside an obstacle; +inf in a world without obstacles.
        """
        points = _points(points)
        return self._reduce(points.shape[0], lambda kind, chunk: kind.signed_distance(points[chunk]))[0]

    def occupied(self, points: np.ndarray, inflation_m: float = 0.0) -> np.ndarray:
        """Points (M, 3) inside an obstacle grown by `inflation_m` [m] (surface included) -> bool (M,)."""
        return self.distance(points) <= inflation_m

    def nearest_obstacle(self, points: np.ndarray) -> NearestObstacle:
        """Nearest obstacle, its closest surface point and signed distance for points (M, 3)."""
        points = _points(points)
        distance, kind, index = self._reduce(points.shape[0], lambda k, chunk: k.signed_distance(points[chunk]))
        closest = np.full(points.shape, np.nan)
        for kind_id, obstacles in enumerate(self._kinds()):
            rows = np.flatnonzero(kind == kind_id)
            if rows.size:
                closest[rows] = obstacles.closest_points(points[rows], index[rows])
        return NearestObstacle(distance_m=distance, point_m=closest, kind=kind, index=index)

    def raycast(self, origins: np.ndarray, directions: np.ndarray, max_range_m: float = np.inf) -> np.ndarray:
        """Distance [m] along M rays to the first obstacle surface, shape (M,).

        Args:
            origins: ray starts [m; ENU], shape (M, 3).
            directions: unit ray directions [ENU], shape (M, 3).
            max_range_m: hits beyond this range count as misses.

        Returns:
            Hit distance [m]; 0 for a ray starting inside an obstacle; inf for a miss.
        """
        origins, directions = _points(origins), _points(directions)
        if origins.shape != directions.shape:
            raise ValueError(f"origins {origins.shape} and directions {directions.shape} must match")
        hit = self._reduce(origins.shape[0], lambda k, chunk: k.ray_distance(origins[chunk], directions[chunk]))[0]
        return np.where(hit <= max_range_m, hit, np.inf)
