"""Per-agent planning grids built from what each agent's sensor has seen of the virtual world.

The `pipeline` planner with `map: sensed` (Gestelt, DESIGN §5; as EGO-Planner): every planning
tick each of N agents casts its range sensor against the virtual world from its current pose
(`gcs.virtual_world.sensor.cast`, one vectorized cast for all agents), the scans are integrated
into the agents' own log-odds maps (`gcs.virtual_world.local_map.LocalMaps`), and each agent
plans on what its map knows:

- a voxel is an obstacle when its log-odds says occupied (p > 0.5); unknown space is free
  (optimistic), so a path may run through what the agent has not seen yet;
- a cell is blocked when its centre is closer than the inflation (largest agent radius plus the
  safety margin) to the cube of an occupied voxel, or when the obstacle-free world grid blocks
  it (outside the geofence, below the minimum altitude).

The maps cover the world's bounds on the planning grid's own lattice (one voxel per cell). The
inflation is kept incrementally: `counts[a, c]` is the number of agent a's occupied voxels within
the inflation of cell c, changed by a fixed stencil where a voxel flips; only cells whose blocked
state changes get their A* move masks recomputed (`gcs.planning.astar.move_masks_at`). All of this
is vectorized over agents and flips; no Python loop over agents runs per tick.

`sense` returns the cells that became blocked in this tick; a trajectory through one of them was
planned before its obstacle was seen and must be replanned (`crossed`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from gcs.geometry import quat_from_yaw
from gcs.planning.astar import SearchGrid, SearchWorkspace, move_masks_at
from gcs.planning.grid import PlanningGrid
from gcs.planning.pipeline_search import AgentSearch
from gcs.virtual_world.local_map import LocalMaps, LogOddsParams
from gcs.virtual_world.sensor import RangeSensor, Scan, cast
from gcs.virtual_world.world import World

_SAMPLE_STEP_FRACTION = 0.5
"""Step along a ray as a fraction of the voxel size [-] (as `LocalMaps.integrate`)."""
_HALF_CELL_DIAGONAL = 0.5 * math.sqrt(3.0)
"""Farthest a point of a cube is from its centre [cells]."""
_NEIGHBOURHOOD = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
"""A cell and its 26 neighbours, (27, 3): the cells whose move masks read a cell."""


def inflation_stencil(inflation_m: float, resolution_m: float) -> np.ndarray:
    """Cell offsets (S, 3) int whose centre is closer than `inflation_m` [m] to the cube of cell (0, 0, 0)."""
    reach = int(np.ceil(inflation_m / resolution_m + 0.5))
    span = np.arange(-reach, reach + 1)
    offsets = np.stack(np.meshgrid(span, span, span, indexing="ij"), axis=-1).reshape(-1, 3)
    gap = np.maximum(np.abs(offsets) - 0.5, 0.0) * resolution_m  # per axis, centre to cube [m]
    return offsets[np.einsum("sk,sk->s", gap, gap) < inflation_m**2]


def within_reach(world: World, positions_m: np.ndarray, range_m: float) -> World:
    """The world with only the obstacles whose bounding box comes within `range_m` [m] of a position (N, 3).

    A ray of that range cannot meet the others, so a cast against this world gives the same scan for
    a fraction of the (rays x obstacles) work in a large world.
    """
    if world.obstacle_count == 0:
        return world
    boxes = world.obstacle_bounding_boxes()  # (K, 2, 3)
    points = np.atleast_2d(positions_m)
    gap = np.maximum(np.maximum(boxes[None, :, 0] - points[:, None], points[:, None] - boxes[None, :, 1]), 0.0)
    near = np.any(np.einsum("nkd,nkd->nk", gap, gap) <= range_m**2, axis=0)
    if np.all(near):
        return world
    split = np.cumsum([world.cylinders.count, world.boxes.count])
    cylinders, boxes_kept, spheres = (np.flatnonzero(part) for part in np.split(near, split))
    return replace(
        world,
        cylinders=world.cylinders.take(cylinders),
        boxes=world.boxes.take(boxes_kept),
        spheres=world.spheres.take(spheres),
    )


class SensedObstacles:
    """One agent's occupied voxels as obstacles for the back-end's exact sample checks (`ObstacleDistance`).

    Args:
        occupied: (X, Y, Z) bool, the agent's occupied voxels (read when first asked: a snapshot).
        grid: the planning grid whose cells they are.
    """

    def __init__(self, occupied: np.ndarray, grid: PlanningGrid) -> None:
        self._occupied = occupied
        self._grid = grid
        self._half_diagonal_m = _HALF_CELL_DIAGONAL * grid.resolution_m
        self._tree: cKDTree | None = None
        self._built = False

    def _nearest(self) -> cKDTree | None:
        """The voxel centres' k-d tree, built on first use (most plans never ask)."""
        if not self._built:
            cells = np.argwhere(self._occupied)
            self._tree = cKDTree(self._grid.centre_of(cells)) if len(cells) else None
            self._built = True
        return self._tree

    def distance(self, points: np.ndarray) -> np.ndarray:
        """A lower bound [m] of the distance from points (M, 3) [m] to the occupied cubes -> (M,).

        The distance to the nearest voxel centre minus half a voxel diagonal (every point of a cube
        is that close to its centre); +inf when nothing has been sensed.
        """
        points = np.atleast_2d(points)
        tree = self._nearest()
        if tree is None:
            return np.full(points.shape[0], np.inf)
        nearest, _ = tree.query(points)
        return np.asarray(nearest, dtype=float) - self._half_diagonal_m


class SensedGrids:
    """N agents' log-odds maps and the inflated planning grids derived from them.

    Args:
        base: the planning grid of the world without its obstacles (geofence, ground), shared by all.
        count: number of agents N.
        inflation_m: obstacle inflation [m] (largest agent radius + safety margin).
        sensor: each agent's range sensor (body frame FLU, at the body origin).
        params: the log-odds update model.
        range_noise_std_m: Gaussian noise of hit ranges [m] (0: none).
        rng: random generator of the noise.
    """

    def __init__(
        self,
        base: PlanningGrid,
        count: int,
        inflation_m: float,
        sensor: RangeSensor,
        *,
        params: LogOddsParams | None = None,
        range_noise_std_m: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.base = base
        self.sensor = sensor
        self.range_noise_std_m = range_noise_std_m
        self.rng = rng
        shape = base.shape
        corner = base.origin_m - 0.5 * base.resolution_m  # lower corner of cell (0, 0, 0)
        self.params = params or LogOddsParams()
        self.log_odds = np.zeros((count, *shape), dtype=np.float32)
        """(N, X, Y, Z): each agent's log-odds map (0 unknown), one voxel per planning cell, updated in place."""
        self._map_origin_m = np.tile(corner, (count, 1))
        self._marks = np.zeros(self.log_odds.size, dtype=np.int64)
        self._mark_base = 0
        self.occupied = np.zeros((count, *shape), dtype=bool)
        """(N, X, Y, Z): voxels each agent believes occupied."""
        self.inflation_m = inflation_m
        self._stencil = inflation_stencil(inflation_m, base.resolution_m)
        self.counts = np.zeros((count, *shape), dtype=np.int32)
        """(N, X, Y, Z): occupied voxels of the agent within the inflation of each cell."""
        # The obstacle-free grid and its move bits: where every agent's grid starts (and restarts on re-inflation).
        self._base_padded = np.pad(base.free, 1, constant_values=False)
        self._base_masks = SearchGrid(base.free, base.resolution_m)._mask
        self.padded_free = np.repeat(self._base_padded[None], count, axis=0)
        """(N, X + 2, Y + 2, Z + 2): free cells of each agent's grid, with an occupied padding layer."""
        self.masks = np.repeat(self._base_masks[None], count, axis=0)
        """(N, padded cells): A* move bits of each agent's grid, in step with `padded_free`."""
        self._workspace = SearchWorkspace(self._base_padded.size)
        self._one_component = np.ones(shape, dtype=np.int32)  # read only: every agent's grid shares it
        self.version = np.zeros(count, dtype=np.int64)
        """(N,): bumped whenever an agent's blocked cells change (cached searches are rebuilt)."""
        self._searches: dict[int, tuple[int, AgentSearch]] = {}

    @property
    def count(self) -> int:
        return int(self.occupied.shape[0])

    @property
    def maps(self) -> LocalMaps:
        """The log-odds maps as `LocalMaps` (a copy), for probability queries and tests."""
        return LocalMaps(self.log_odds.copy(), self._map_origin_m, self.base.resolution_m, self.params)

    def set_inflation(self, inflation_m: float) -> None:
        """Re-inflate every agent's sensed obstacles by `inflation_m` [m] (the maps are kept)."""
        self.inflation_m = inflation_m
        self._stencil = inflation_stencil(inflation_m, self.base.resolution_m)
        self.counts[:] = 0
        self.padded_free[:] = self._base_padded[None]
        self.masks[:] = self._base_masks[None]
        touched = self._spread(np.flatnonzero(self.occupied), 1)
        self._refresh(np.unique(touched))
        self.version += 1

    # -- sensing ---------------------------------------------------------------------------------
    def sense(self, world: World, positions_m: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
        """Scan the world from every agent's pose, integrate, update the grids.

        Args:
            world: the virtual world the sensors see (its obstacles).
            positions_m: sensor positions [m; ENU], (N, 3).
            yaw_rad: headings [rad], (N,).

        Returns:
            Cells that became blocked, as sorted flat indices into (N, X, Y, Z).
        """
        nearby = within_reach(world, positions_m, self.sensor.max_range_m)
        scan = cast(
            nearby, self.sensor, positions_m, quat_from_yaw(yaw_rad),
            range_noise_std_m=self.range_noise_std_m, rng=self.rng,
        )  # fmt: skip
        added, removed = self._integrate(scan)
        flat_occupied = self.occupied.reshape(-1)
        flat_occupied[added] = True
        flat_occupied[removed] = False
        if added.size == 0 and removed.size == 0:
            return np.zeros(0, dtype=np.int64)
        touched = np.concatenate([self._spread(added, 1), self._spread(removed, -1)])
        return self._refresh(np.unique(touched))

    def _integrate(self, scan: Scan) -> tuple[np.ndarray, np.ndarray]:
        """Integrate a scan into the maps in place (`LocalMaps.integrate`, compiled); the flat voxels
        that became occupied and those that stopped being occupied."""
        from gcs.planning.sensed_compiled import integrate_kernel  # numba loads only where planning runs

        n, rays = scan.ranges_m.shape
        resolution = self.base.resolution_m
        step = _SAMPLE_STEP_FRACTION * resolution
        t = ((np.arange(math.ceil(scan.max_range_m / step)) + 0.5) * step).astype(np.float32)
        agent_of_ray = np.repeat(np.arange(n, dtype=np.int64), rays)
        start = ((scan.origins_m - self._map_origin_m) / resolution)[agent_of_ray].astype(np.float32)
        direction = (scan.directions.reshape(-1, 3) / resolution).astype(np.float32)
        self._mark_base += 4
        p = self.params
        return integrate_kernel(
            self.log_odds, self._marks, self._mark_base, start, direction,
            np.ascontiguousarray(scan.ranges_m.reshape(-1), dtype=float), np.ascontiguousarray(scan.hit.reshape(-1)),
            agent_of_ray, t, float(resolution), float(p.miss_log_odds), float(p.hit_log_odds),
            float(p.min_log_odds), float(p.max_log_odds), float(p.occupied_log_odds),
        )  # fmt: skip

    def _spread(self, voxels: np.ndarray, sign: int) -> np.ndarray:
        """Add `sign` to the counts of the cells within the inflation of flat voxels (K,); the cells touched."""
        if voxels.size == 0:
            return np.zeros(0, dtype=np.int64)
        shape = np.array(self.occupied.shape)
        index = np.stack(np.unravel_index(voxels, self.occupied.shape), axis=-1)  # (K, 4)
        cells = index[:, None, 1:] + self._stencil[None]  # (K, S, 3)
        inside = np.all((cells >= 0) & (cells < shape[1:]), axis=-1)
        agent = np.broadcast_to(index[:, None, 0], inside.shape)[inside]
        cells = cells[inside]
        flat = np.ravel_multi_index((agent, cells[:, 0], cells[:, 1], cells[:, 2]), self.occupied.shape)
        np.add.at(self.counts.reshape(-1), flat, sign)
        return flat

    def _refresh(self, cells: np.ndarray) -> np.ndarray:
        """Re-derive the blocked state of flat cells (C,) of (N, X, Y, Z); fix the move masks around changes."""
        agent, i, j, k = np.unravel_index(cells, self.occupied.shape)
        padded_shape = self.padded_free.shape
        padded = np.ravel_multi_index((agent, i + 1, j + 1, k + 1), padded_shape)
        free_now = self.base.free[i, j, k] & (self.counts.reshape(-1)[cells] == 0)
        padded_flat = self.padded_free.reshape(-1)
        changed = padded_flat[padded] != free_now
        if not np.any(changed):
            return np.zeros(0, dtype=np.int64)
        newly_blocked = cells[changed & ~free_now]
        padded_flat[padded[changed]] = free_now[changed]
        # Every cell whose moves read a changed cell: the changed cells and their 26 neighbours, inside the grid.
        around = np.stack([i[changed], j[changed], k[changed]], axis=-1)[:, None, :] + 1 + _NEIGHBOURHOOD[None]
        inner = np.all((around >= 1) & (around <= np.array(padded_shape[1:]) - 2), axis=-1)
        owner = np.broadcast_to(agent[changed][:, None], inner.shape)[inner]
        around = around[inner]
        stale = np.unique(np.ravel_multi_index((owner, around[:, 0], around[:, 1], around[:, 2]), padded_shape))
        self.masks.reshape(-1)[stale] = move_masks_at(self.padded_free, stale)
        self.version[np.unique(agent[changed])] += 1
        return newly_blocked

    def crossed(self, newly_blocked: np.ndarray, points_m: np.ndarray, relevant: np.ndarray) -> np.ndarray:
        """Which agents' points pass a newly blocked cell of their own grid -> bool (N,).

        Args:
            newly_blocked: sorted flat cells of (N, X, Y, Z), as `sense` returns them.
            points_m: each agent's trajectory samples [m; ENU], (T, N, 3).
            relevant: (T, N) bool, the samples to check (e.g. those before the trajectory's end).
        """
        n = self.count
        if newly_blocked.size == 0:
            return np.zeros(n, dtype=bool)
        shape = np.array(self.base.shape)
        index = np.rint((points_m - self.base.origin_m) / self.base.resolution_m).astype(np.int64)
        inside = relevant & np.all((index >= 0) & (index < shape), axis=-1)
        index = np.clip(index, 0, shape - 1)
        agent = np.broadcast_to(np.arange(n)[None, :], inside.shape)
        flat = np.ravel_multi_index((agent, index[..., 0], index[..., 1], index[..., 2]), self.occupied.shape)
        position = np.minimum(np.searchsorted(newly_blocked, flat), newly_blocked.size - 1)
        hit = inside & (newly_blocked[position] == flat)
        return np.any(hit, axis=0)

    # -- planning on the sensed grid ------------------------------------------------------------------
    def grid(self, agent: int) -> PlanningGrid:
        """Agent's planning grid: free where neither the base grid nor a sensed obstacle blocks.

        `clearance_m` is a lower bound (the inflation in free cells, -inf elsewhere: the exact check
        then asks the sensed obstacles), and `component` one label for all free cells (unknown space
        is free, so the sensed map rarely splits the free space; an unreachable goal ends the search
        at its expansion budget instead).
        """
        free = np.ascontiguousarray(self.padded_free[agent, 1:-1, 1:-1, 1:-1])
        clearance = np.where(free, self.inflation_m, -np.inf)
        return PlanningGrid(
            origin_m=self.base.origin_m,
            resolution_m=self.base.resolution_m,
            free=free,
            clearance_m=clearance,
            component=self._one_component,
            inflation_m=self.inflation_m,
        )

    def obstacles(self, agent: int) -> SensedObstacles:
        """Agent's occupied voxels as obstacles for the back-end."""
        return SensedObstacles(self.occupied[agent].copy(), self.base)

    def search(
        self, agent: int, *, corridor_growth_m: float, max_expansions: int, heuristic_weight: float
    ) -> AgentSearch:
        """The pipeline stages over agent's sensed grid (cached until its blocked cells change)."""
        cached = self._searches.get(agent)
        version = int(self.version[agent])
        if cached is not None and cached[0] == version:
            return cached[1]
        from gcs.planning.sensed_compiled import summed_occupancy_kernel

        grid = self.grid(agent)
        search_grid = SearchGrid(grid.free, grid.resolution_m, move_mask=self.masks[agent], workspace=self._workspace)
        search = AgentSearch(
            self.obstacles(agent), grid,
            clearance_weight=0.0, clearance_reference_m=1.0, corridor_growth_m=corridor_growth_m,
            max_expansions=max_expansions, heuristic_weight=heuristic_weight, search_grid=search_grid,
            table=summed_occupancy_kernel(grid.free),
        )  # fmt: skip
        self._searches[agent] = (version, search)
        return search
