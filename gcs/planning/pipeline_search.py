"""One agent's plan through the pipeline stages: grid cells -> A* -> corridor -> back-end.

Pure with respect to the agents: everything about other agents arrives as blocked cells.
Shared by the `pipeline` planner (which owns statuses, priorities and broadcasting) and by
the benchmarks that time a single agent-replan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.planning.astar import SearchGrid
from gcs.planning.backend import BackendLimits, ObstacleDistance, fit_in_corridor
from gcs.planning.base import PlanStatus
from gcs.planning.corridor import Corridor, build_corridor
from gcs.planning.grid import PlanningGrid
from gcs.planning.trajectory import Polynomial

START_SEARCH_CELLS = 3
"""How far [cells] to look for a free cell when the start lies in the inflated zone."""
GOAL_SEARCH_CELLS = 2
"""How far [cells] to look for a free cell when the goal lies in the inflated zone."""
_ESCAPE_SPEED_M_S = 0.5
"""Assumed speed [m/s] while leaving an inflated zone: how long corridor checks are skipped."""


@dataclass(frozen=True, slots=True)
class SearchOutcome:
    """Result of planning one agent.

    Attributes:
        polynomial: the trajectory, or None.
        status: TRACKING with a trajectory; NO_PATH when the search failed; TRACKING with no
            trajectory when the path exists but no trajectory fitted (caller stops and retries).
        message: why, for the operator ('' when fine).
        corridor: the corridor used (for drawing and tests), or None.
        cells: the A* path cells (P, 3), or None.
        goal_blocked: the goal cell is among the `blocked` cells (another agent holds there): NO_PATH.
    """

    polynomial: Polynomial | None
    status: PlanStatus
    message: str
    corridor: Corridor | None = None
    cells: np.ndarray | None = None
    goal_blocked: bool = False


class AgentSearch:
    """The pipeline stages over one planning grid.

    Args:
        world: the obstacles the trajectory samples are checked against exactly (the virtual world,
            or an agent's sensed obstacles).
        grid: the inflated planning grid.
        clearance_weight: A* cost factor at zero clearance beyond the inflation is 1 + this [-].
        clearance_reference_m: clearance [m] beyond the inflation at which the factor reaches 1.
        corridor_growth_m: box growth limit [m].
        max_expansions: A* expansion budget.
        heuristic_weight: A* heuristic weight (1: optimal; > 1: weighted A*, cost <= weight x optimal).
        search_grid: the A* grid of `grid` when its owner keeps one up to date (then `clearance_weight`
            is not applied here); None: built from `grid`.
        table: `grid.summed_occupancy()` when the caller has it; None: computed here.
    """

    def __init__(
        self,
        world: ObstacleDistance,
        grid: PlanningGrid,
        *,
        clearance_weight: float,
        clearance_reference_m: float,
        corridor_growth_m: float,
        max_expansions: int,
        heuristic_weight: float = 1.0,
        search_grid: SearchGrid | None = None,
        table: np.ndarray | None = None,
    ) -> None:
        self.world = world
        self.grid = grid
        if search_grid is None:
            extra = np.clip(1.0 - (grid.clearance_m - grid.inflation_m) / clearance_reference_m, 0.0, 1.0)
            cost = 1.0 + clearance_weight * np.where(grid.free, extra, 0.0)
            search_grid = SearchGrid(grid.free, grid.resolution_m, cost)
        self.search_grid = search_grid
        self.table = grid.summed_occupancy() if table is None else table
        self.corridor_growth_m = corridor_growth_m
        self.max_expansions = max_expansions
        self.heuristic_weight = heuristic_weight

    def blocked_cells(self, centres_m: np.ndarray, radius_m: float) -> np.ndarray:
        """Flat padded indices (int64, may repeat) of the cells whose box comes closer than `radius_m` [m]
        to any point (K, 3) [m].

        Exact per cell box (not by cell centre), so that every point of every other cell is at least
        `radius_m` from each point: a path, corridor or trajectory kept in the free cells then clears the
        points by the same distance the trajectory conflict check asks for.
        """
        if centres_m.size == 0:
            return np.zeros(0, dtype=np.int64)
        grid = self.grid
        resolution = grid.resolution_m
        centres_m = np.atleast_2d(centres_m)
        reach = int(np.ceil(radius_m / resolution)) + 1
        span = np.arange(-reach, reach + 1)  # cell steps along one axis, (L,)
        base = grid.index_of(centres_m)  # (K, 3)
        within = (centres_m - grid.centre_of(base)) / resolution  # the point in its cell [cells], in [-1/2, 1/2]
        # Squared gap [cells^2] per axis from the point to the box of each cell step along it, (K, 3, L);
        # steps that leave the grid get an infinite gap.
        gap = np.maximum(np.abs(span[None, None, :] - within[:, :, None]) - 0.5, 0.0) ** 2
        stepped = base[:, :, None] + span[None, None, :]
        gap[(stepped < 0) | (stepped >= np.array(grid.shape)[None, :, None])] = np.inf
        total = gap[:, 0, :, None, None] + gap[:, 1, None, :, None] + gap[:, 2, None, None, :]  # (K, L, L, L)
        point, step = np.nonzero(total.reshape(len(base), -1) < (radius_m / resolution) ** 2)
        sxy, sz = self.search_grid._strides
        strides = np.array([sxy, sz, 1], dtype=np.int64)
        offsets = (span[:, None, None] * sxy + span[None, :, None] * sz + span[None, None, :]).ravel()
        return ((base + 1) @ strides)[point] + offsets[step]

    def cells_of(self, flat: np.ndarray) -> np.ndarray:
        """Unpadded cells (M, 3) int64 of flat padded indices (M,) (as `blocked_cells` gives them)."""
        sxy, sz = self.search_grid._strides
        i, rest = np.divmod(np.asarray(flat, dtype=np.int64), sxy)
        j, k = np.divmod(rest, sz)
        return np.stack([i, j, k], axis=1) - 1

    def flat_of(self, cell: np.ndarray) -> int:
        """Flat padded index of one unpadded cell (3,) (as `blocked_cells` gives them)."""
        i, j, k = (int(v) for v in cell)
        return self.search_grid.flat((i, j, k))

    def _corridor(self, cells: np.ndarray, start_m: np.ndarray, goal_m: np.ndarray, blocked: np.ndarray) -> Corridor:
        """The corridor of an A* path, kept out of the `blocked` cells (other agents) as A* was.

        Without this the shortcut and the boxes (static obstacles only) cut back into the keep-out
        around a holding agent that A* went around, the trajectory conflicts with that agent, and
        every retry gives the same corridor: the agent waits for an agent that never moves.
        The prefix sums are rebuilt over the path's box plus the growth limit only, the only cells
        the shortcut and the boxes can reach (the same corridor as over the whole grid). That costs
        a few ms on long paths, so the planner asks for it only when the cheaper corridor conflicts.
        """
        grid = self.grid
        growth = max(0, int(np.floor(self.corridor_growth_m / grid.resolution_m)))
        low = np.maximum(cells.min(axis=0) - growth, 0)
        high = np.minimum(cells.max(axis=0) + growth + 1, np.array(grid.shape))
        taken = self.cells_of(blocked) if blocked.size else np.zeros((0, 3), dtype=np.int64)
        taken = taken[np.all((taken >= low) & (taken < high), axis=1)]
        if taken.size == 0:
            return build_corridor(grid, cells, start_m, goal_m, max_growth_m=self.corridor_growth_m, table=self.table)
        window = tuple(slice(int(a), int(b)) for a, b in zip(low, high, strict=True))
        free = grid.free[window].copy()
        free[tuple((taken - low).T)] = False
        local = PlanningGrid(
            origin_m=grid.origin_m + grid.resolution_m * low,
            resolution_m=grid.resolution_m,
            free=free,
            clearance_m=grid.clearance_m[window],
            component=grid.component[window],
            inflation_m=grid.inflation_m,
        )
        return build_corridor(local, cells - low, start_m, goal_m, max_growth_m=self.corridor_growth_m)

    def plan(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        acceleration: np.ndarray,
        start_time_s: float,
        goal: np.ndarray,
        limits: BackendLimits,
        blocked: np.ndarray | None = None,
        *,
        corridor_avoids_blocked: bool = False,
    ) -> SearchOutcome:
        """Plan from a moving state (3,) each [m, m/s, m/s^2; ENU] at `start_time_s` to rest at `goal` (3,).

        `blocked`: flat padded cells (int64) occupied for this search only (other agents); A* avoids
        them, and so do the shortcut and the corridor boxes when `corridor_avoids_blocked` (else
        these see the static obstacles only and may cut back into blocked cells; cheaper).
        """
        grid = self.grid
        start = _free_cell(grid, position, START_SEARCH_CELLS, limits.check_dt_s)
        if start is None:
            return SearchOutcome(None, PlanStatus.NO_PATH, "start is deep inside the inflated obstacles")
        goal_free = _free_cell(grid, goal, GOAL_SEARCH_CELLS, limits.check_dt_s)
        if goal_free is None:
            return SearchOutcome(None, PlanStatus.NO_PATH, "goal lies within the obstacle safety margin")
        (start_cell, skip_s), (goal_cell, skip_last_s) = start, goal_free
        start_t, goal_t = tuple(int(v) for v in start_cell), tuple(int(v) for v in goal_cell)
        if grid.component[start_t] != grid.component[goal_t]:
            return SearchOutcome(None, PlanStatus.NO_PATH, "goal unreachable: no free connection from the start")
        if blocked is not None and blocked.size and self.flat_of(goal_cell) in blocked:
            return SearchOutcome(None, PlanStatus.NO_PATH, "goal blocked by other agents", goal_blocked=True)
        cells, _, expansions = self.search_grid.search_cells(
            start_t,  # type: ignore[arg-type]
            goal_t,  # type: ignore[arg-type]
            max_expansions=self.max_expansions,
            blocked=np.zeros(0, dtype=np.int64) if blocked is None else blocked,
            heuristic_weight=self.heuristic_weight,
        )
        if cells is None:
            why = "search budget exhausted" if expansions > self.max_expansions else "blocked by other agents"
            return SearchOutcome(None, PlanStatus.NO_PATH, f"no path to the goal ({why})")
        if corridor_avoids_blocked and blocked is not None and blocked.size:
            corridor = self._corridor(cells, position, goal, blocked)
        else:
            growth_m = self.corridor_growth_m
            corridor = build_corridor(grid, cells, position, goal, max_growth_m=growth_m, table=self.table)
        polynomial = fit_in_corridor(
            corridor,
            velocity,
            acceleration,
            start_time_s,
            limits,
            self.world,
            skip_corridor_until_s=skip_s,
            skip_corridor_last_s=skip_last_s,
            grid=grid,
        )
        if polynomial is None:
            return SearchOutcome(None, PlanStatus.TRACKING, "no trajectory fits the corridor", corridor, cells)
        return SearchOutcome(polynomial, PlanStatus.TRACKING, "", corridor, cells)


def _free_cell(
    grid: PlanningGrid, point: np.ndarray, search_cells: int, check_dt_s: float
) -> tuple[np.ndarray, float] | None:
    """The cell of `point` (3,) if free, else the nearest free one within `search_cells`, with the time [s]
    to skip while the agent moves between them (None when no free cell is that close)."""
    cell = grid.index_of(point[None])[0]
    if grid.is_free(cell[None])[0]:
        return cell, 0.0
    nearest = grid.nearest_free(point, search_cells)
    if nearest is None:
        return None
    return nearest, float(np.linalg.norm(grid.centre_of(nearest) - point)) / _ESCAPE_SPEED_M_S + check_dt_s
