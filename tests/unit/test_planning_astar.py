"""A* against brute-force Dijkstra on small grids; corridor containment of the shortcut path."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from gcs.planning.astar import SearchGrid
from gcs.planning.corridor import build_corridor
from gcs.planning.grid import NEIGHBOUR_OFFSETS, PlanningGrid
from gcs.virtual_world.world_file import load_world

pytestmark = pytest.mark.unit


def _move_allowed(free: np.ndarray, cell: np.ndarray, offset: np.ndarray) -> bool:
    """No corner cutting: every cell of the bounding box of cell and cell + offset is free."""
    shape = np.array(free.shape)
    target = cell + offset
    if np.any(target < 0) or np.any(target >= shape):
        return False
    low, high = np.minimum(cell, target), np.maximum(cell, target)
    return bool(np.all(free[low[0] : high[0] + 1, low[1] : high[1] + 1, low[2] : high[2] + 1]))


def _dijkstra_cost(free: np.ndarray, cost: np.ndarray, start: tuple, goal: tuple, resolution: float) -> float:
    shape = free.shape
    index = np.arange(free.size).reshape(shape)
    rows, cols, weights = [], [], []
    for cell in itertools.product(*(range(s) for s in shape)):
        if not free[cell]:
            continue
        for offset in NEIGHBOUR_OFFSETS:
            if _move_allowed(free, np.array(cell), offset):
                target = tuple(np.array(cell) + offset)
                rows.append(index[cell])
                cols.append(index[target])
                weights.append(resolution * np.linalg.norm(offset) * 0.5 * (cost[cell] + cost[target]))
    graph = csr_matrix((weights, (rows, cols)), shape=(free.size, free.size))
    distances = dijkstra(graph, indices=index[start])
    return float(distances[index[goal]])


@pytest.mark.parametrize("seed", range(12))
def test_astar_cost_matches_dijkstra(seed):
    rng = np.random.default_rng(seed)
    shape = (7, 6, 3) if seed % 2 else (9, 9, 1)
    free = rng.random(shape) > 0.3
    cost = 1.0 + rng.random(shape) * (seed % 3)
    cells = np.argwhere(free)
    start, goal = (tuple(int(v) for v in cells[i]) for i in rng.choice(len(cells), 2, replace=False))
    grid = SearchGrid(free, 0.5, cost)
    path, path_cost, _ = grid.search(start, goal)
    expected = _dijkstra_cost(free, cost, start, goal, 0.5)
    if np.isinf(expected):
        assert path is None
        return
    assert path is not None
    assert path[0] == start and path[-1] == goal
    assert path_cost == pytest.approx(expected, rel=1e-9)
    # The returned cells form a valid, corner-cut-free chain whose cost is the reported one.
    recomputed = 0.0
    for a, b in itertools.pairwise(path):
        step = np.subtract(b, a)
        assert np.max(np.abs(step)) == 1 and _move_allowed(free, np.array(a), step)
        recomputed += 0.5 * np.linalg.norm(step) * 0.5 * (cost[a] + cost[b])
    assert recomputed == pytest.approx(path_cost, rel=1e-9)


def test_astar_reports_unreachable_and_blocked():
    free = np.ones((6, 6, 1), dtype=bool)
    free[3, :, 0] = False  # a wall across the grid
    grid = SearchGrid(free, 1.0)
    path, cost, _ = grid.search((0, 0, 0), (5, 5, 0))
    assert path is None and np.isinf(cost)
    open_grid = SearchGrid(np.ones((5, 5, 1), dtype=bool), 1.0)
    blocked = {open_grid.flat((2, y, 0)) for y in range(5)}
    assert open_grid.search((0, 2, 0), (4, 2, 0), blocked=blocked)[0] is None
    assert open_grid.search((0, 2, 0), (4, 2, 0))[0] is not None


def test_corridor_contains_the_path_and_is_free():
    world = load_world("forest")
    grid = PlanningGrid.build(world, resolution_m=0.2, inflation_m=0.35, min_altitude_m=0.3)
    search = SearchGrid(grid.free, grid.resolution_m)
    start, goal = np.array([-9.0, -6.0, 1.5]), np.array([9.0, 6.0, 1.5])
    start_cell = tuple(int(v) for v in grid.index_of(start[None])[0])
    goal_cell = tuple(int(v) for v in grid.index_of(goal[None])[0])
    path, _, _ = search.search(start_cell, goal_cell)
    assert path is not None
    corridor = build_corridor(grid, np.array(path), start, goal, max_growth_m=1.0)
    waypoints, boxes = corridor.waypoints_m, corridor.boxes_m
    assert np.allclose(waypoints[0], start) and np.allclose(waypoints[-1], goal)
    assert len(waypoints) < len(path) / 2  # shortcutting (then seed splitting) keeps few vertices
    for i in range(len(boxes)):
        samples = waypoints[i] + np.linspace(0, 1, 50)[:, None] * (waypoints[i + 1] - waypoints[i])
        assert np.all((samples >= boxes[i, 0] - 1e-9) & (samples <= boxes[i, 1] + 1e-9)), f"piece {i} leaves its box"
        # Every cell of the box is free, so its whole volume is within half a cell diagonal of free centres.
        low = grid.index_of((boxes[i, 0] + 0.5 * grid.resolution_m)[None])[0]
        high = grid.index_of((boxes[i, 1] - 0.5 * grid.resolution_m)[None])[0]
        assert np.all(grid.free[low[0] : high[0] + 1, low[1] : high[1] + 1, low[2] : high[2] + 1])
    inside = np.linspace(boxes[:, 0], boxes[:, 1], 7).reshape(-1, 3)
    assert np.min(world.distance(inside)) >= 0.35 - np.sqrt(3) / 2 * 0.2 - 1e-9
