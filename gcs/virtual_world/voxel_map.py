"""Voxel occupancy grid and Euclidean distance field built from a World, for planners.

Grid convention: voxel (i, j, k) is the cube [origin + (i, j, k) r, origin + (i+1, j+1, k+1) r)
with r the resolution [m], centred at origin + ((i, j, k) + 0.5) r; arrays are indexed
[x, y, z]. A* planners take `OccupancyGrid` (boolean array + origin + resolution); trajectory
optimisers take `VoxelMap.distance_at` (distance field with its gradient).

Rasterisation is analytic: a voxel is occupied when its centre lies within `inflation_m` of
an obstacle (exact signed distance, computed only inside each obstacle's bounding box), or,
with `conservative=True`, when the voxel cube may touch the inflated obstacle (centre within
inflation plus half the voxel diagonal). The distance field is scipy's exact Euclidean
distance transform (Maurer et al. 2003) of the occupancy, in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.world import World

_SEGMENT_STEP_FRACTION = 0.5
"""Sampling step along segments as a fraction of the resolution [-] (<= 1/2 so no voxel is skipped)."""
_CHUNK_SAMPLES = 1 << 21
"""Largest batch of segment samples tested at once [points]; bounds peak memory."""
_SIZE_TOLERANCE = 1e-9
"""Relative slack when dividing the bounds into voxels, so 10 m / 0.1 m is 100 voxels, not 101 [-]."""


def _points(points: np.ndarray) -> np.ndarray:
    array = np.asarray(points, dtype=float)
    return array[None, :] if array.ndim == 1 else array


@dataclass(frozen=True, slots=True)
class OccupancyGrid:
    """Boolean occupancy on a regular grid.

    Attributes:
        occupied: True where a voxel is blocked, shape (nx, ny, nz) bool, indexed [x, y, z].
        origin_m: world position of the lower corner of voxel (0, 0, 0) [m; ENU], shape (3,).
        resolution_m: voxel edge length [m].
    """

    occupied: np.ndarray
    origin_m: np.ndarray
    resolution_m: float

    def __post_init__(self) -> None:
        occupied = np.asarray(self.occupied, dtype=bool)
        origin = np.asarray(self.origin_m, dtype=float).reshape(-1)
        if occupied.ndim != 3 or min(occupied.shape) < 1:
            raise ValueError(f"occupied must be a non-empty 3D array, got shape {occupied.shape}")
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError("origin_m must be three finite numbers [m]")
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0.0):
            raise ValueError(f"resolution_m must be > 0, got {self.resolution_m}")
        object.__setattr__(self, "occupied", occupied)
        object.__setattr__(self, "origin_m", origin)
        object.__setattr__(self, "resolution_m", float(self.resolution_m))

    @property
    def shape(self) -> tuple[int, int, int]:
        nx, ny, nz = self.occupied.shape
        return int(nx), int(ny), int(nz)

    @property
    def extent(self) -> AxisAlignedBox:
        """The volume the grid covers [m]."""
        return AxisAlignedBox(self.origin_m, self.origin_m + np.array(self.shape) * self.resolution_m)

    def index_of(self, points: np.ndarray) -> np.ndarray:
        """Voxel indices (M, 3) int of points (M, 3) [m]; may be out of range (see contains_index)."""
        return np.floor((_points(points) - self.origin_m) / self.resolution_m).astype(np.int64)

    def centre_of(self, indices: np.ndarray) -> np.ndarray:
        """World position [m] (M, 3) of the centres of voxels `indices` (M, 3)."""
        return self.origin_m + (np.asarray(indices, dtype=float) + 0.5) * self.resolution_m

    def contains_index(self, indices: np.ndarray) -> np.ndarray:
        """Indices (M, 3) inside the grid -> bool (M,)."""
        indices = np.atleast_2d(indices)
        return np.all((indices >= 0) & (indices < np.array(self.shape)), axis=1)

    def centres_m(self) -> np.ndarray:
        """Centres of all voxels [m], shape (nx, ny, nz, 3)."""
        axes = [self.origin_m[a] + (np.arange(n) + 0.5) * self.resolution_m for a, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def occupied_at(self, points: np.ndarray, *, outside_occupied: bool = True) -> np.ndarray:
        """Occupancy of the voxels holding points (M, 3) [m] -> bool (M,); outside the grid -> outside_occupied."""
        index = self.index_of(points)
        inside = self.contains_index(index)
        clipped = np.clip(index, 0, np.array(self.shape) - 1)
        value = self.occupied[clipped[:, 0], clipped[:, 1], clipped[:, 2]]
        return np.where(inside, value, outside_occupied)

    def segments_collide(self, starts: np.ndarray, ends: np.ndarray, *, outside_occupied: bool = True) -> np.ndarray:
        """Whether straight segments (S, 3) -> (S, 3) [m] pass through an occupied voxel -> bool (S,).

        Each segment is sampled at a step of at most half a voxel (both ends included).
        """
        starts, ends = _points(starts), _points(ends)
        if starts.shape != ends.shape:
            raise ValueError(f"starts {starts.shape} and ends {ends.shape} must match")
        count = starts.shape[0]
        if count == 0:
            return np.zeros(0, dtype=bool)
        longest = float(np.max(np.linalg.norm(ends - starts, axis=1)))
        samples = max(2, math.ceil(longest / (_SEGMENT_STEP_FRACTION * self.resolution_m)) + 1)
        fractions = np.linspace(0.0, 1.0, samples)[None, :, None]
        result = np.zeros(count, dtype=bool)
        step = max(1, _CHUNK_SAMPLES // samples)
        for begin in range(0, count, step):
            rows = slice(begin, min(begin + step, count))
            a, b = starts[rows, None, :], ends[rows, None, :]
            points = (a + fractions * (b - a)).reshape(-1, 3)
            hits = self.occupied_at(points, outside_occupied=outside_occupied).reshape(-1, samples)
            result[rows] = hits.any(axis=1)
        return result

    def first_collision(self, trajectories: np.ndarray, *, outside_occupied: bool = True) -> np.ndarray:
        """Index of the first colliding step of each sampled trajectory, -1 if it is free.

        Args:
            trajectories: positions [m; ENU], shape (M, T, 3); consecutive samples are joined
                by straight segments.
            outside_occupied: whether leaving the grid counts as a collision.

        Returns:
            (M,) int: the smallest t such that the segment from sample t to t + 1 (or, for
            T = 1, the sample itself) meets an occupied voxel; -1 if none does.
        """
        trajectories = np.asarray(trajectories, dtype=float)
        if trajectories.ndim != 3 or trajectories.shape[2] != 3:
            raise ValueError(f"trajectories must have shape (M, T, 3), got {trajectories.shape}")
        m, t, _ = trajectories.shape
        if t == 1:
            hits = self.occupied_at(trajectories[:, 0], outside_occupied=outside_occupied)[:, None]
        else:
            starts = trajectories[:, :-1].reshape(-1, 3)
            ends = trajectories[:, 1:].reshape(-1, 3)
            hits = self.segments_collide(starts, ends, outside_occupied=outside_occupied).reshape(m, t - 1)
        return np.where(hits.any(axis=1), np.argmax(hits, axis=1), -1)

    def trajectories_collide(self, trajectories: np.ndarray, *, outside_occupied: bool = True) -> np.ndarray:
        """Sampled trajectories (M, T, 3) [m] that meet an occupied voxel -> bool (M,)."""
        return self.first_collision(trajectories, outside_occupied=outside_occupied) >= 0

    def inflated(self, radius_m: float) -> OccupancyGrid:
        """The grid with every voxel whose centre is within radius_m [m] of an occupied centre also occupied."""
        if radius_m <= 0.0 or not self.occupied.any():
            return self
        distance = distance_transform_edt(~self.occupied, sampling=self.resolution_m)
        return OccupancyGrid(distance <= radius_m, self.origin_m, self.resolution_m)


def _signed_distance_field(occupied: np.ndarray, resolution_m: float) -> np.ndarray:
    """Distance [m] from each voxel centre to the boundary of the occupied set: > 0 free, < 0 occupied.

    EDT gives centre-to-centre distances to the nearest voxel of the other class; the surface
    lies about half a voxel before that centre, hence the half-voxel shift.
    """
    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    if occupied.all():
        return np.full(occupied.shape, -np.inf)
    outside = distance_transform_edt(~occupied, sampling=resolution_m)
    # Inside distances only matter for occupied voxels: transform just their bounding block,
    # padded by one voxel. Clamping a free voxel outside the block onto the (free) padding
    # layer moves it closer to every voxel in the block, so the result is exact.
    filled = np.nonzero(occupied)
    block = tuple(slice(max(int(i.min()) - 1, 0), int(i.max()) + 2) for i in filled)
    inside = np.zeros(occupied.shape)
    inside[block] = distance_transform_edt(occupied[block], sampling=resolution_m)
    half = 0.5 * resolution_m
    return np.where(occupied, half - inside, outside - half)


def rasterize(
    world: World,
    resolution_m: float,
    *,
    inflation_m: float = 0.0,
    bounds: AxisAlignedBox | None = None,
    conservative: bool = False,
) -> OccupancyGrid:
    """Occupancy grid of the world's obstacles, grown by inflation_m [m], over `bounds` (default world.bounds).

    One vectorized block per obstacle (the voxels inside its inflated bounding box).
    """
    if not (math.isfinite(resolution_m) and resolution_m > 0.0):
        raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
    if inflation_m < 0.0:
        raise ValueError(f"inflation_m must be >= 0, got {inflation_m}")
    bounds = world.bounds if bounds is None else bounds
    shape = np.maximum(1, np.ceil(bounds.size_m / resolution_m * (1.0 - _SIZE_TOLERANCE))).astype(np.int64)
    origin = bounds.min_m
    occupied = np.zeros(tuple(shape), dtype=bool)
    threshold = inflation_m + (0.5 * math.sqrt(3.0) * resolution_m if conservative else 0.0)
    for obstacles in (world.cylinders, world.boxes, world.spheres):
        boxes = obstacles.bounding_boxes()
        low = np.clip(np.ceil((boxes[:, 0] - threshold - origin) / resolution_m - 0.5), 0, shape - 1).astype(np.int64)
        high = np.clip(np.floor((boxes[:, 1] + threshold - origin) / resolution_m - 0.5), -1, shape - 1)
        high = high.astype(np.int64)
        for k in np.flatnonzero(np.all(high >= low, axis=1)):
            axes = [origin[a] + (np.arange(low[k, a], high[k, a] + 1) + 0.5) * resolution_m for a in range(3)]
            centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
            inside = obstacles.take(np.array([k])).signed_distance(centres.reshape(-1, 3))[:, 0] <= threshold
            block = tuple(slice(low[k, a], high[k, a] + 1) for a in range(3))
            occupied[block] |= inside.reshape(centres.shape[:3])
    return OccupancyGrid(occupied, origin, resolution_m)


@dataclass(frozen=True, slots=True)
class VoxelMap:
    """Occupancy grid with its signed Euclidean distance field.

    Attributes:
        grid: the (inflated) occupancy.
        signed_distance_m: distance [m] from each voxel centre to the nearest occupied region,
            negative inside it, shape (nx, ny, nz); +inf everywhere if nothing is occupied.
        inflation_m: how far the obstacles were grown before rasterising [m].
    """

    grid: OccupancyGrid
    signed_distance_m: np.ndarray
    inflation_m: float = 0.0

    @staticmethod
    def from_grid(grid: OccupancyGrid, inflation_m: float = 0.0) -> VoxelMap:
        """Distance field of an existing grid (for example an agent's local map)."""
        return VoxelMap(grid, _signed_distance_field(grid.occupied, grid.resolution_m), inflation_m)

    @staticmethod
    def from_world(
        world: World,
        resolution_m: float,
        *,
        inflation_m: float = 0.0,
        bounds: AxisAlignedBox | None = None,
        conservative: bool = False,
    ) -> VoxelMap:
        """Rasterise the world (see `rasterize`) and compute its distance field."""
        grid = rasterize(world, resolution_m, inflation_m=inflation_m, bounds=bounds, conservative=conservative)
        return VoxelMap.from_grid(grid, inflation_m)

    def occupied_at(self, points: np.ndarray, *, outside_occupied: bool = True) -> np.ndarray:
        """Nearest-voxel occupancy at points (M, 3) [m] -> bool (M,)."""
        return self.grid.occupied_at(points, outside_occupied=outside_occupied)

    def distance_at(self, points: np.ndarray) -> np.ndarray:
        """Trilinearly interpolated signed distance [m] at points (M, 3) [m] -> (M,).

        Points outside the grid take the value at the nearest point of the grid's centre lattice.
        """
        return self.distance_and_gradient_at(points)[0]

    def distance_and_gradient_at(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Trilinear signed distance [m] (M,) and its gradient [m/m] (M, 3) at points (M, 3) [m].

        Outside the lattice of voxel centres the values are those at the nearest lattice point.
        Without any occupied voxel the distance is +inf and the gradient zero.
        """
        points = _points(points)
        field = self.signed_distance_m
        if not np.any(np.isfinite(field)):
            return np.full(points.shape[0], field.flat[0]), np.zeros_like(points)
        shape = np.array(field.shape)
        u = (points - self.grid.origin_m) / self.grid.resolution_m - 0.5
        i0 = np.clip(np.floor(u), 0, np.maximum(shape - 2, 0)).astype(np.int64)
        i1 = np.minimum(i0 + 1, shape - 1)
        degenerate = i1 == i0
        f = np.where(degenerate, 0.0, np.clip(u - i0, 0.0, 1.0))
        xs, ys, zs = (i0[:, 0], i1[:, 0]), (i0[:, 1], i1[:, 1]), (i0[:, 2], i1[:, 2])
        corners = np.array([[[field[xs[a], ys[b], zs[d]] for d in range(2)] for b in range(2)] for a in range(2)])
        weights = [np.stack([1.0 - f[:, axis], f[:, axis]]) for axis in range(3)]
        slopes = [np.where(degenerate[:, axis], 0.0, np.array([[-1.0], [1.0]])) for axis in range(3)]
        value = np.einsum("abdm,am,bm,dm->m", corners, *weights)
        gradient = np.column_stack(
            [
                np.einsum("abdm,am,bm,dm->m", corners, slopes[0], weights[1], weights[2]),
                np.einsum("abdm,am,bm,dm->m", corners, weights[0], slopes[1], weights[2]),
                np.einsum("abdm,am,bm,dm->m", corners, weights[0], weights[1], slopes[2]),
            ]
        )
        return value, gradient / self.grid.resolution_m
