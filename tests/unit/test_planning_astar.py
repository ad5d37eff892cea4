"""A* (compiled and Python reference) against brute-force Dijkstra and each other; corridor containment."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from gcs.planning.astar import SearchGrid
from gcs.planning.backend import BackendLimits, fit_in_corridor
from gcs.planning.corridor import (
    build_corridor,
    corridor_cells,
    grow_box,
    reference_corridor_cells,
    reference_grow_box,
    reference_shortcut,
    shortcut,
)
from gcs.planning.grid import NEIGHBOUR_OFFSETS, PlanningGrid
from gcs.planning.trajectory import evaluate, evaluate_fast, minimum_jerk_fast, minimum_jerk_from_state
from gcs.virtual_world.generators import generate_forest
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world

pytestmark = pytest.mark.unit


def _chain_cost(path, free: np.ndarray, cost: np.ndarray, resolution_m: float) -> float:
    """Cost of `path`, asserting it is a chain of single, corner-cut-free moves."""
    total = 0.0
    for a, b in itertools.pairwise(path):
        step = np.subtract(b, a)
        assert np.max(np.abs(step)) == 1 and _move_allowed(free, np.array(a), step)
        total += resolution_m * np.linalg.norm(step) * 0.5 * (cost[a] + cost[b])
    return total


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


@pytest.mark.parametrize("method", ["search", "reference_search"])
@pytest.mark.parametrize("seed", range(12))
def test_astar_cost_matches_dijkstra(seed, method):
    rng = np.random.default_rng(seed)
    shape = (7, 6, 3) if seed % 2 else (9, 9, 1)
    free = rng.random(shape) > 0.3
    cost = 1.0 + rng.random(shape) * (seed % 3)
    cells = np.argwhere(free)
    start, goal = (tuple(int(v) for v in cells[i]) for i in rng.choice(len(cells), 2, replace=False))
    grid = SearchGrid(free, 0.5, cost)
    path, path_cost, _ = getattr(grid, method)(start, goal)
    expected = _dijkstra_cost(free, cost, start, goal, 0.5)
    if np.isinf(expected):
        assert path is None
        return
    assert path is not None
    assert path[0] == start and path[-1] == goal
    assert path_cost == pytest.approx(expected, rel=1e-9)
    # The returned cells form a valid, corner-cut-free chain whose cost is the reported one.
    assert _chain_cost(path, free, cost, 0.5) == pytest.approx(path_cost, rel=1e-9)


@pytest.mark.parametrize("method", ["search", "reference_search"])
def test_astar_reports_unreachable_and_blocked(method):
    free = np.ones((6, 6, 1), dtype=bool)
    free[3, :, 0] = False  # a wall across the grid
    grid = SearchGrid(free, 1.0)
    path, cost, _ = getattr(grid, method)((0, 0, 0), (5, 5, 0))
    assert path is None and np.isinf(cost)
    open_grid = SearchGrid(np.ones((5, 5, 1), dtype=bool), 1.0)
    blocked = {open_grid.flat((2, y, 0)) for y in range(5)}
    search = getattr(open_grid, method)
    assert search((0, 2, 0), (4, 2, 0), blocked=blocked)[0] is None
    assert search((0, 2, 0), (4, 2, 0))[0] is not None
    assert search((0, 2, 0), (4, 2, 0), blocked={open_grid.flat((4, 2, 0))})[0] is None  # a blocked goal
    assert search((0, 2, 0), (4, 2, 0), max_expansions=2)[0] is None  # budget exhausted


@pytest.mark.parametrize("weight", [1.2, 2.0])
@pytest.mark.parametrize("seed", range(8))
def test_weighted_astar_is_within_its_bound_and_matches_the_reference(seed, weight):
    """Weighted A* (f = g + w h): a valid path costing at most w x the Dijkstra optimum, same in both searches."""
    rng = np.random.default_rng(100 + seed)
    shape = (14, 12, 5)
    free = rng.random(shape) > 0.35
    cost = 1.0 + rng.random(shape) * (seed % 3)
    cells = np.argwhere(free)
    start, goal = (tuple(int(v) for v in cells[i]) for i in rng.choice(len(cells), 2, replace=False))
    grid = SearchGrid(free, 0.2, cost)
    compiled = grid.search(start, goal, heuristic_weight=weight)
    reference = grid.reference_search(start, goal, heuristic_weight=weight)
    assert compiled == reference
    expected = _dijkstra_cost(free, cost, start, goal, 0.2)
    path, path_cost, _ = compiled
    if np.isinf(expected):
        assert path is None
        return
    assert path is not None and path[0] == start and path[-1] == goal
    assert expected - 1e-12 <= path_cost <= weight * expected + 1e-12
    assert _chain_cost(path, free, cost, 0.2) == pytest.approx(path_cost, rel=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_weighted_astar_expands_fewer_cells_in_a_pillar_forest(seed):
    """The case the weight is for: pillars spanning the height give many near-optimal paths to expand."""
    bounds = AxisAlignedBox(np.array([-8.0, -4.0, 0.0]), np.array([8.0, 4.0, 3.0]))
    pillars = generate_forest(np.random.default_rng(seed), area_min_xy_m=(-6.0, -4.0), area_max_xy_m=(6.0, 4.0),
                              count=8, radius_range_m=(0.15, 0.3), height_range_m=(3.0, 3.0),
                              min_gap_m=1.2)  # fmt: skip
    grid = PlanningGrid.build(World(bounds=bounds, cylinders=pillars), resolution_m=0.2, inflation_m=0.35,
                              min_altitude_m=0.3)  # fmt: skip
    search = SearchGrid(grid.free, grid.resolution_m)
    start, goal = (tuple(int(v) for v in grid.index_of(np.array(p))[0]) for p in ([-7.5, 0.3, 1.5], [7.5, -0.5, 1.5]))
    optimal = search.search(start, goal)  # type: ignore[arg-type]
    weighted = search.search(start, goal, heuristic_weight=1.2)  # type: ignore[arg-type]
    assert optimal[0] is not None and weighted[0] is not None
    assert optimal[1] <= weighted[1] <= 1.2 * optimal[1]
    assert weighted[2] < 0.5 * optimal[2]


def test_weight_below_one_is_rejected():
    grid = SearchGrid(np.ones((3, 3, 1), dtype=bool), 1.0)
    with pytest.raises(ValueError, match="heuristic_weight"):
        grid.search((0, 0, 0), (2, 2, 0), heuristic_weight=0.5)


def test_compiled_astar_equals_reference_on_random_grids():
    """Same path cost, path and expansions (ties broken alike), with blocked cells and cost factors;
    repeated searches on one grid also check that the stamped workspaces need no clearing."""
    rng = np.random.default_rng(7)
    for trial in range(60):
        shape = tuple(int(v) for v in rng.integers(3, 24, 3))
        free = rng.random(shape) > rng.uniform(0.1, 0.5)
        if free.sum() < 2:
            continue
        cost = 1.0 + rng.random(shape) * (trial % 3)
        grid = SearchGrid(free, float(rng.uniform(0.1, 1.0)), cost)
        cells = np.argwhere(free)
        for _ in range(3):
            start, goal = (tuple(int(v) for v in cells[i]) for i in rng.choice(len(cells), 2, replace=False))
            blocked = set(rng.choice(free.size, int(rng.integers(0, 30))).tolist())
            compiled = grid.search(start, goal, blocked=blocked)
            reference = grid.reference_search(start, goal, blocked=blocked)
            assert compiled[1] == pytest.approx(reference[1], rel=1e-12)
            assert compiled == reference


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


def test_backend_checks_with_the_grid_give_the_same_trajectory_as_exact_distances():
    """The compiled sample checks (corridor boxes + the grid's clearance bound) decide as the numpy checks
    with exact distances everywhere: the refinement takes the same steps, so the trajectory is identical."""
    world = load_world("forest")
    grid = PlanningGrid.build(world, resolution_m=0.2, inflation_m=0.35, min_altitude_m=0.3)
    search = SearchGrid(grid.free, grid.resolution_m)
    rng = np.random.default_rng(8)
    limits = BackendLimits(max_speed_m_s=2.0, max_acceleration_m_s2=3.0, min_clearance_m=0.1)
    free_cells = np.argwhere(grid.free)
    fitted = 0
    for _ in range(6):
        start, goal = (tuple(int(v) for v in free_cells[i]) for i in rng.choice(len(free_cells), 2, replace=False))
        path, _, _ = search.search(start, goal, heuristic_weight=1.2)
        if path is None:
            continue
        start_m, goal_m = grid.centre_of(np.array([start, goal]))
        corridor = build_corridor(grid, np.array(path), start_m, goal_m, max_growth_m=1.0)
        velocity = rng.normal(size=3)
        with_grid = fit_in_corridor(corridor, velocity, np.zeros(3), 2.0, limits, world, grid=grid)
        exact = fit_in_corridor(corridor, velocity, np.zeros(3), 2.0, limits, world, grid=None)
        assert (with_grid is None) == (exact is None)
        if with_grid is not None and exact is not None:
            fitted += 1
            np.testing.assert_array_equal(with_grid.knots_s, exact.knots_s)
            np.testing.assert_array_equal(with_grid.coefficients, exact.coefficients)
    assert fitted >= 3


def test_compiled_corridor_kernels_equal_their_references():
    world = load_world("forest")
    grid = PlanningGrid.build(world, resolution_m=0.2, inflation_m=0.35, min_altitude_m=0.3)
    search, table = SearchGrid(grid.free, grid.resolution_m), grid.summed_occupancy()
    rng = np.random.default_rng(3)
    free_cells = np.argwhere(grid.free)
    upper = np.array(grid.shape) - 1
    for _ in range(8):
        start, goal = (tuple(int(v) for v in free_cells[i]) for i in rng.choice(len(free_cells), 2, replace=False))
        path, _, _ = search.search(start, goal)
        if path is None:
            continue
        cells = np.array(path)
        keep = shortcut(grid, cells)
        assert keep == reference_shortcut(grid, cells)
        for a, b in itertools.pairwise(keep):
            low, high = np.minimum(cells[a], cells[b]), np.maximum(cells[a], cells[b])
            limits = (np.maximum(low - 5, 0), np.minimum(high + 5, upper))
            for got, expected in zip(grow_box(table, low, high, *limits), reference_grow_box(table, low, high, *limits),
                                     strict=True):  # fmt: skip
                np.testing.assert_array_equal(got, expected)
        for growth in (0, 5):
            for got, expected in zip(corridor_cells(grid, table, cells, growth),
                                     reference_corridor_cells(grid, table, cells, growth), strict=True):  # fmt: skip
                np.testing.assert_array_equal(got, expected)


def test_compiled_evaluation_equals_the_numpy_reference():
    """Padded banks (agents with different segment counts), times before, inside, on and after the knots."""
    rng = np.random.default_rng(11)
    agents, segments = 9, 6
    coefficients = rng.normal(size=(agents, segments, 6, 3))
    knots = np.full((agents, segments + 1), np.inf)
    for agent in range(agents):
        used = int(rng.integers(1, segments + 1))
        knots[agent, : used + 1] = np.cumsum(rng.uniform(0.05, 2.0, used + 1)) - 1.0
    t = np.concatenate([rng.uniform(-2.0, 14.0, 300), knots[np.isfinite(knots)]])
    for derivatives in (1, 3, 4):
        reference = evaluate(coefficients, knots, t, derivatives=derivatives)
        compiled = evaluate_fast(coefficients, knots, t, derivatives=derivatives)
        assert len(compiled) == derivatives
        for got, expected in zip(compiled, reference, strict=True):
            assert got.shape == expected.shape == (t.size, agents, 3)
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(expected).max()))


def test_banded_minimum_jerk_solves_the_constraints():
    rng = np.random.default_rng(5)
    for segments in (1, 2, 7, 60):
        waypoints = rng.normal(size=(segments + 1, 3)) * 5.0
        durations = rng.uniform(0.05, 3.0, segments)
        velocity, acceleration = rng.normal(size=3), rng.normal(size=3)
        coefficients = minimum_jerk_from_state(waypoints, durations, velocity, acceleration)
        knots = np.concatenate([[0.0], np.cumsum(durations)])
        p, v, a, _ = (x[:, 0] for x in evaluate(coefficients[None], knots[None], knots))
        np.testing.assert_allclose(p, waypoints, atol=1e-8)
        np.testing.assert_allclose(v[0], velocity, atol=1e-8)
        np.testing.assert_allclose(a[0], acceleration, atol=1e-8)
        np.testing.assert_allclose(v[-1], 0.0, atol=1e-8)
        # The compiled build + direct LAPACK solve gives the same coefficients (to rounding).
        fast = minimum_jerk_fast(waypoints, durations, velocity, acceleration)
        np.testing.assert_allclose(fast, coefficients, rtol=1e-9, atol=1e-9 * np.abs(coefficients).max())
        # C^4 at interior knots: derivatives from both sides agree.
        before, after = knots[1:-1] - 1e-7, knots[1:-1] + 1e-7
        for left, right in zip(evaluate(coefficients[None], knots[None], before)[1:],
                               evaluate(coefficients[None], knots[None], after)[1:], strict=True):  # fmt: skip
            np.testing.assert_allclose(left, right, atol=1e-3 * max(1.0, float(np.abs(left).max(initial=0.0))))
