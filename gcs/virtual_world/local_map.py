"""Per-agent probabilistic occupancy maps built from simulated scans (log-odds, OctoMap-style).

Each of N agents keeps its own voxel grid of log-odds l = log(p / (1 - p)), l = 0 meaning
unknown. A scan raises l by `hit_log_odds` in the voxel at each ray's hit point and lowers it
by `miss_log_odds` in the voxels the ray crossed before it, each voxel at most once per scan
("occupied wins" when rays disagree), then clamps to [min_log_odds, max_log_odds] so the map
can change its mind (Hornung et al., "OctoMap", Autonomous Robots 2013, eq. 2-3; defaults are
OctoMap's: p_hit 0.7, p_miss 0.4, clamp 0.12 .. 0.97). Rays are traversed by sampling every
half voxel. All agents are updated in one vectorized pass.

Grids are all the same shape; their origins lie on one global lattice (multiples of the
resolution), so a map can follow its agent by whole-voxel shifts (`recentred`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.sensor import Scan
from gcs.virtual_world.voxel_map import OccupancyGrid

_SAMPLE_STEP_FRACTION = 0.5
"""Step along a ray as a fraction of the voxel size [-]."""
_CHUNK_SAMPLES = 1 << 20
"""Largest batch of ray samples converted to voxel indices at once [points]."""


def _logit(probability: float) -> float:
    return math.log(probability / (1.0 - probability))


@dataclass(frozen=True, slots=True)
class LogOddsParams:
    """Sensor model and clamping of the log-odds update (OctoMap defaults).

    Attributes:
        hit_log_odds: added where a ray ends on an obstacle (> 0).
        miss_log_odds: added where a ray passed through (< 0).
        min_log_odds: lower clamp.
        max_log_odds: upper clamp.
        occupied_log_odds: voxels above this count as occupied (0: p > 0.5).
    """

    hit_log_odds: float = _logit(0.7)
    miss_log_odds: float = _logit(0.4)
    min_log_odds: float = _logit(0.12)
    max_log_odds: float = _logit(0.97)
    occupied_log_odds: float = 0.0

    def __post_init__(self) -> None:
        if not (self.hit_log_odds > 0.0 > self.miss_log_odds):
            raise ValueError("hit_log_odds must be > 0 and miss_log_odds < 0")
        if not (self.min_log_odds < 0.0 < self.max_log_odds):
            raise ValueError("the clamp must satisfy min_log_odds < 0 < max_log_odds")


@dataclass(frozen=True, slots=True)
class LocalMaps:
    """N agents' log-odds voxel grids.

    Attributes:
        log_odds: shape (N, nx, ny, nz) float32, 0 = unknown.
        origin_m: lower corner of each agent's voxel (0, 0, 0) [m; ENU], shape (N, 3), on the
            lattice of multiples of resolution_m.
        resolution_m: voxel edge [m].
        params: the update model.
    """

    log_odds: np.ndarray
    origin_m: np.ndarray
    resolution_m: float
    params: LogOddsParams = field(default_factory=LogOddsParams)

    def __post_init__(self) -> None:
        if self.log_odds.ndim != 4 or self.origin_m.shape != (self.log_odds.shape[0], 3):
            raise ValueError(f"log_odds (N, nx, ny, nz) {self.log_odds.shape} and origin_m (N, 3) do not match")
        if not self.resolution_m > 0.0:
            raise ValueError(f"resolution_m must be > 0, got {self.resolution_m}")

    @staticmethod
    def centred(
        centres_m: np.ndarray,
        size_m: tuple[float, float, float],
        resolution_m: float,
        params: LogOddsParams | None = None,
    ) -> LocalMaps:
        """Unknown maps of about size_m [m] around each of N centres (N, 3) [m]."""
        centres = np.atleast_2d(np.asarray(centres_m, dtype=float))
        shape = np.maximum(1, np.round(np.asarray(size_m, dtype=float) / resolution_m)).astype(np.int64)
        origin = np.floor((centres - 0.5 * shape * resolution_m) / resolution_m + 0.5) * resolution_m
        log_odds = np.zeros((centres.shape[0], *shape.tolist()), dtype=np.float32)
        return LocalMaps(log_odds, origin, float(resolution_m), params or LogOddsParams())

    @staticmethod
    def fixed(
        agent_count: int, bounds: AxisAlignedBox, resolution_m: float, params: LogOddsParams | None = None
    ) -> LocalMaps:
        """Unknown maps all covering `bounds` [m] (origin snapped down to the lattice)."""
        origin = np.floor(bounds.min_m / resolution_m) * resolution_m
        shape = np.maximum(1, np.ceil((bounds.max_m - origin) / resolution_m - 1e-9)).astype(np.int64)
        log_odds = np.zeros((agent_count, *shape.tolist()), dtype=np.float32)
        return LocalMaps(log_odds, np.tile(origin, (agent_count, 1)), float(resolution_m), params or LogOddsParams())

    @property
    def agent_count(self) -> int:
        return int(self.log_odds.shape[0])

    @property
    def grid_shape(self) -> tuple[int, int, int]:
        _, nx, ny, nz = self.log_odds.shape
        return int(nx), int(ny), int(nz)

    def _flatten(self, agent: np.ndarray, voxel: np.ndarray) -> np.ndarray:
        """Flat index into log_odds of voxel indices (..., 3) in the maps of `agent` (broadcast to ...)."""
        nx, ny, nz = self.grid_shape
        return ((agent * nx + voxel[..., 0]) * ny + voxel[..., 1]) * nz + voxel[..., 2]

    def _linear_index(self, agent: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Flat index into log_odds of points (K, 3) [m] in agent's (K,) map; -1 outside it."""
        index = np.floor((points - self.origin_m[agent]) / self.resolution_m).astype(np.int64)
        inside = np.all((index >= 0) & (index < np.array(self.grid_shape)), axis=1)
        return np.where(inside, self._flatten(agent, index), -1)

    def integrate(self, scan: Scan) -> LocalMaps:
        """The maps after one scan of all agents (scan rows are agents, in the same order)."""
        n, rays = scan.ranges_m.shape
        if n != self.agent_count:
            raise ValueError(f"scan has {n} agents, the maps {self.agent_count}")
        shape = np.array(self.grid_shape)
        step = _SAMPLE_STEP_FRACTION * self.resolution_m
        t = ((np.arange(math.ceil(scan.max_range_m / step)) + 0.5) * step).astype(np.float32)
        # Free up to half a voxel before a hit (so the hit voxel is not cleared), to the end on a miss.
        free_until = np.where(scan.hit, scan.ranges_m - 0.5 * self.resolution_m, scan.ranges_m).reshape(-1)
        agent_of_ray = np.repeat(np.arange(n), rays)
        # Ray starts and directions in voxel units of each agent's own grid.
        start = ((scan.origins_m - self.origin_m) / self.resolution_m)[agent_of_ray].astype(np.float32)
        direction = (scan.directions.reshape(-1, 3) / self.resolution_m).astype(np.float32)
        free = np.zeros(self.log_odds.size, dtype=bool)
        batch = max(1, _CHUNK_SAMPLES // t.size)
        for begin in range(0, n * rays, batch):
            rows = slice(begin, min(begin + batch, n * rays))
            valid = t[None, :] < free_until[rows, None]
            flat = np.broadcast_to(agent_of_ray[rows, None], valid.shape)
            # One axis at a time on (rays, samples) arrays: long inner loops, no length-3 axis.
            for axis in range(3):
                voxel = np.floor(start[rows, axis, None] + t[None, :] * direction[rows, axis, None]).astype(np.int64)
                valid &= (voxel >= 0) & (voxel < shape[axis])
                flat = flat * shape[axis] + voxel
            free[flat[valid]] = True
        hit_rays = np.flatnonzero(scan.hit.reshape(-1))
        ends = start[hit_rays] + scan.ranges_m.reshape(-1)[hit_rays, None] * direction[hit_rays]
        voxel = np.floor(ends).astype(np.int64)
        inside = np.all((voxel >= 0) & (voxel < shape), axis=1)
        hit = np.zeros(self.log_odds.size, dtype=bool)
        hit[self._flatten(agent_of_ray[hit_rays], voxel)[inside]] = True
        free &= ~hit

        log_odds = self.log_odds.copy()
        flat_view = log_odds.reshape(-1)
        p = self.params
        flat_view[free] = np.maximum(flat_view[free] + p.miss_log_odds, p.min_log_odds)
        flat_view[hit] = np.minimum(flat_view[hit] + p.hit_log_odds, p.max_log_odds)
        return LocalMaps(log_odds, self.origin_m, self.resolution_m, self.params)

    def recentred(self, centres_m: np.ndarray) -> LocalMaps:
        """The maps moved by whole voxels to centre on centres (N, 3) [m]; uncovered voxels become unknown."""
        shape = np.array(self.grid_shape)
        centres = np.atleast_2d(np.asarray(centres_m, dtype=float))
        origin = np.floor((centres - 0.5 * shape * self.resolution_m) / self.resolution_m + 0.5) * self.resolution_m
        shift = np.round((origin - self.origin_m) / self.resolution_m).astype(np.int64)  # (N, 3) voxels
        axes = [np.arange(n) for n in shape]
        # new[a, i, j, k] = old[a, i + sx, j + sy, k + sz] where that lies inside the old grid.
        src = [axes[d][None, :] + shift[:, d, None] for d in range(3)]  # each (N, n_d)
        valid = [(s >= 0) & (s < shape[d]) for d, s in enumerate(src)]
        src = [np.clip(s, 0, shape[d] - 1) for d, s in enumerate(src)]
        a = np.arange(self.agent_count)[:, None, None, None]
        gathered = self.log_odds[a, src[0][:, :, None, None], src[1][:, None, :, None], src[2][:, None, None, :]]
        mask = valid[0][:, :, None, None] & valid[1][:, None, :, None] & valid[2][:, None, None, :]
        return LocalMaps(np.where(mask, gathered, 0.0).astype(np.float32), origin, self.resolution_m, self.params)

    def log_odds_at(self, points_m: np.ndarray) -> np.ndarray:
        """Log-odds in each agent's own map at its query points (N, M, 3) [m] -> (N, M); 0 outside the map."""
        points = np.asarray(points_m, dtype=float)
        n, m, _ = points.shape
        agent = np.repeat(np.arange(n), m)
        flat = self._linear_index(agent, points.reshape(-1, 3))
        values = self.log_odds.reshape(-1)[np.maximum(flat, 0)]
        return np.where(flat >= 0, values, 0.0).reshape(n, m)

    def probability_at(self, points_m: np.ndarray) -> np.ndarray:
        """Occupancy probability (N, M) at points (N, M, 3) [m]; 0.5 where unknown or outside the map."""
        return 1.0 / (1.0 + np.exp(-self.log_odds_at(points_m)))

    def occupied_at(self, points_m: np.ndarray, *, unknown_occupied: bool = False) -> np.ndarray:
        """Whether each agent believes its points (N, M, 3) [m] are occupied -> bool (N, M)."""
        values = self.log_odds_at(points_m)
        occupied = values > self.params.occupied_log_odds
        return occupied | (unknown_occupied & (values == 0.0))

    def grid(self, agent: int, *, unknown_occupied: bool = False) -> OccupancyGrid:
        """Agent's belief as a boolean grid for a planner (A*, VoxelMap.from_grid)."""
        values = self.log_odds[agent]
        occupied = (values > self.params.occupied_log_odds) | (unknown_occupied & (values == 0.0))
        return OccupancyGrid(occupied, self.origin_m[agent], self.resolution_m)
