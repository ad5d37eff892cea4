"""The planning grid: an inflated occupancy map of the virtual world with clearance and connectivity.

A regular grid of cubic cells covers the world's bounds (ENU, [m]). A cell is *free* when
its centre is inside the geofence and at least `inflation_m` from every obstacle surface
(exact signed distance from `World.distance`, which is also kept as the clearance field: an
exact Euclidean distance field sampled at the cell centres, DESIGN §5). The front-end search
(A*), the shortcutting and the safe-flight-corridor construction all read this grid.

Cells are addressed by integer (i, j, k) and, inside the search, by a flat index into the
grid padded with one layer of occupied cells (so neighbour lookups need no bounds checks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from gcs.virtual_world.world import World

NEIGHBOUR_OFFSETS = np.array(
    [(di, dj, dk) for di in (-1, 0, 1) for dj in (-1, 0, 1) for dk in (-1, 0, 1) if (di, dj, dk) != (0, 0, 0)]
)
"""The 26 neighbour steps of a cell, shape (26, 3)."""

_CONNECTIVITY_26 = np.ones((3, 3, 3), dtype=bool)
_MAX_CELLS = 40_000_000
"""Largest grid built [cells]; beyond it the resolution is too fine for the world [-]."""


@dataclass(frozen=True, eq=False)
class PlanningGrid:
    """Inflated occupancy grid of a world.

    Attributes:
        origin_m: centre of cell (0, 0, 0) [m; ENU], shape (3,).
        resolution_m: cell edge [m].
        free: (X, Y, Z) bool, True where a centre of the agent may be.
        clearance_m: (X, Y, Z) exact distance [m] from each cell centre to the nearest obstacle
            surface (negative inside; +inf in a world without obstacles).
        component: (X, Y, Z) int, label of the 26-connected free region of each cell (0 = occupied).
        inflation_m: obstacle inflation used for `free` [m] (agent radius + margin).
    """

    origin_m: np.ndarray
    resolution_m: float
    free: np.ndarray
    clearance_m: np.ndarray
    component: np.ndarray
    inflation_m: float

    @staticmethod
    def build(
        world: World,
        *,
        resolution_m: float,
        inflation_m: float,
        min_altitude_m: float = 0.0,
        extra_occupied: np.ndarray | None = None,
    ) -> PlanningGrid:
        """Rasterise `world` at `resolution_m` [m], inflating obstacles by `inflation_m` [m].

        Args:
            world: the virtual world (obstacles, bounds, geofence).
            resolution_m: cell edge [m], > 0.
            inflation_m: a cell is free only if its centre is at least this far from every obstacle [m].
            min_altitude_m: cells with centres below this height [m; ENU z] are occupied (the ground).
            extra_occupied: optional (X, Y, Z) bool of further occupied cells (e.g. a sensed local map).
        """
        if not resolution_m > 0.0:
            raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
        low = world.bounds.min_m + 0.5 * resolution_m
        shape = np.maximum(1, np.floor((world.bounds.max_m - world.bounds.min_m) / resolution_m + 1e-9)).astype(int)
        cells = int(np.prod(shape))
        if cells > _MAX_CELLS:
            raise ValueError(f"grid of {shape.tolist()} cells at {resolution_m} m is too large; coarsen the resolution")
        axes = [low[a] + resolution_m * np.arange(shape[a]) for a in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        clearance = world.distance(centres).reshape(tuple(shape))
        inside = world.geofence.contains(centres).reshape(tuple(shape))
        free = inside & (clearance >= inflation_m) & (centres[:, 2].reshape(tuple(shape)) >= min_altitude_m)
        if extra_occupied is not None:
            free &= ~extra_occupied
        component, _ = ndimage.label(free, structure=_CONNECTIVITY_26)
        return PlanningGrid(low, float(resolution_m), free, clearance, component, float(inflation_m))

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.free.shape)  # type: ignore[return-value]

    def index_of(self, points: np.ndarray) -> np.ndarray:
        """Cell (i, j, k) holding each point (M, 3) [m], clipped into the grid -> int (M, 3)."""
        index = np.rint((np.atleast_2d(points) - self.origin_m) / self.resolution_m).astype(int)
        return np.clip(index, 0, np.array(self.shape) - 1)

    def centre_of(self, index: np.ndarray) -> np.ndarray:
        """Centres [m] of cells (M, 3) int -> (M, 3)."""
        return self.origin_m + self.resolution_m * np.asarray(index, dtype=float)

    def is_free(self, index: np.ndarray) -> np.ndarray:
        """Free flags of cells (M, 3) int -> bool (M,)."""
        index = np.atleast_2d(index)
        return self.free[index[:, 0], index[:, 1], index[:, 2]]

    def nearest_free(self, point: np.ndarray, max_cells: int = 3) -> np.ndarray | None:
        """The free cell (3,) int nearest to `point` (3,) [m] within `max_cells` cells, or None."""
        centre = self.index_of(point[None])[0]
        low = np.maximum(centre - max_cells, 0)
        high = np.minimum(centre + max_cells + 1, np.array(self.shape))
        block = self.free[low[0] : high[0], low[1] : high[1], low[2] : high[2]]
        candidates = np.argwhere(block) + low
        if candidates.size == 0:
            return None
        distance = np.linalg.norm(self.centre_of(candidates) - point, axis=1)
        return candidates[int(np.argmin(distance))]

    def segment_free(self, start_m: np.ndarray, end_m: np.ndarray) -> bool:
        """Whether every cell the segment start->end [m] passes is free (sampled at a quarter cell)."""
        length = float(np.linalg.norm(end_m - start_m))
        samples = max(2, int(np.ceil(4.0 * length / self.resolution_m)) + 1)
        points = start_m + np.linspace(0.0, 1.0, samples)[:, None] * (end_m - start_m)
        return bool(np.all(self.is_free(self.index_of(points))))

    def summed_occupancy(self) -> np.ndarray:
        """3-D prefix sums of occupied cells, shape (X+1, Y+1, Z+1), for O(1) box queries."""
        occupied = (~self.free).astype(np.int32)
        table = np.zeros(tuple(s + 1 for s in self.shape), dtype=np.int32)
        table[1:, 1:, 1:] = occupied.cumsum(0).cumsum(1).cumsum(2)
        return table

    def padded_free(self) -> np.ndarray:
        """`free` with one layer of occupied cells around it, shape (X+2, Y+2, Z+2)."""
        return np.pad(self.free, 1, constant_values=False)
