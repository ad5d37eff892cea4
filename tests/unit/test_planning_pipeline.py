"""The pipeline planner: trajectory limits and continuity, NO_PATH / REJECTED holds, registry configs."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.config_files import ConfigError
from gcs.planning import PlanStatus, available_planners, load_planner_config, make_planner
from gcs.planning.trajectory import Polynomial, minimum_jerk_from_state
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.primitives import Boxes
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world
from tests.unit.planning_helpers import RADIUS_M, planning_inputs

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def forest():
    return load_world("forest")


def _caged_world() -> World:
    """An 8 x 8 x 3 m room; the goal region around (2, 2) is enclosed by four walls, floor to ceiling."""
    walls = np.array([[2.0, 1.0, 1.5], [2.0, 3.0, 1.5], [1.0, 2.0, 1.5], [3.0, 2.0, 1.5]])
    half = np.array([[1.2, 0.1, 1.5], [1.2, 0.1, 1.5], [0.1, 1.2, 1.5], [0.1, 1.2, 1.5]])
    bounds = AxisAlignedBox(np.array([-4.0, -4.0, 0.0]), np.array([4.0, 4.0, 3.0]))
    return World(bounds=bounds, boxes=Boxes(walls, half, np.zeros(4)))


def test_trajectory_respects_limits_and_corridor(forest):
    planner = make_planner("pipeline", forest, count=1)
    update = planner.update(planning_inputs(0.0, [[-9.0, -6.0, 1.5]], [[9.0, 6.0, 1.5]]))
    assert update.status[0] == PlanStatus.TRACKING
    trajectory = planner.trajectory(0)
    t = np.arange(0.0, trajectory.end_time_s, 0.01)
    p, v, a, _ = trajectory.sample(t)
    config = planner.config
    assert np.max(np.linalg.norm(v, axis=1)) <= 1.02 * config.max_speed_m_s
    assert np.max(np.linalg.norm(a, axis=1)) <= 1.02 * config.max_acceleration_m_s2
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) <= 1.02 * config.max_speed_m_s * 0.01 + 1e-9
    assert np.min(forest.distance(p)) >= RADIUS_M
    np.testing.assert_allclose(p[-1], [9.0, 6.0, 1.5], atol=1e-6)
    np.testing.assert_allclose(v[0], 0.0, atol=1e-9)


def test_replan_on_goal_change_is_continuous(forest):
    planner = make_planner("pipeline", forest, count=1)
    planner.update(planning_inputs(0.0, [[-9.0, 0.0, 1.5]], [[9.0, 0.0, 1.5]]))
    before = planner.sample(3.0)
    update = planner.update(planning_inputs(3.0, before.position, [[9.0, -6.0, 2.0]], before.velocity))
    assert update.replanned[0] and update.status[0] == PlanStatus.TRACKING
    after = planner.sample(3.0)
    np.testing.assert_allclose(after.position, before.position, atol=1e-9)
    np.testing.assert_allclose(after.velocity, before.velocity, atol=1e-9)
    np.testing.assert_allclose(after.acceleration, before.acceleration, atol=1e-6)
    assert np.linalg.norm(before.velocity) > 0.5  # it really was moving when the goal changed
    np.testing.assert_allclose(planner.trajectory(0).sample([1e6])[0][0], [9.0, -6.0, 2.0], atol=1e-6)


def test_unreachable_goal_holds_with_no_path():
    world = _caged_world()
    planner = make_planner("pipeline", world, count=1)
    start = np.array([[-3.0, -3.0, 1.5]])
    update = planner.update(planning_inputs(0.0, start, [[2.0, 2.0, 1.5]]))
    assert update.status[0] == PlanStatus.NO_PATH
    assert "unreachable" in update.messages[0]
    for t in np.linspace(0.0, 10.0, 21):
        sample = planner.sample(t)
        np.testing.assert_allclose(sample.position, start)  # holds: never a straight line into the cage
        np.testing.assert_allclose(sample.velocity, 0.0)
    assert planner.update(planning_inputs(1.5, start, [[2.0, 2.0, 1.5]])).status[0] == PlanStatus.NO_PATH


@pytest.mark.parametrize(
    ("goal", "reason"),
    [([2.0, 1.0, 1.5], "inside an obstacle"), ([25.0, 0.0, 1.5], "outside the geofence"), ([0.0, 0.0, 9.0], "z above")],
)
def test_invalid_goal_is_rejected_with_reason(goal, reason):
    planner = make_planner("pipeline", _caged_world(), count=2)
    start = np.array([[-3.0, -3.0, 1.5], [-3.0, 3.0, 1.5]])
    update = planner.update(planning_inputs(0.0, start, [goal, [-1.0, 3.0, 1.5]]))
    assert update.status[0] == PlanStatus.REJECTED and reason in update.messages[0]
    assert update.status[1] == PlanStatus.TRACKING
    np.testing.assert_allclose(planner.sample(5.0).position[0], start[0])


def test_two_agents_swapping_places_keep_apart():
    bounds = AxisAlignedBox(np.array([-6.0, -3.0, 0.0]), np.array([6.0, 3.0, 3.0]))
    planner = make_planner("pipeline", World(bounds=bounds), count=2)
    start = np.array([[-4.0, 0.0, 1.5], [4.0, 0.0, 1.5]])
    planner.update(planning_inputs(0.0, start, start[::-1]))
    t = np.arange(0.0, 20.0, 0.05)
    positions = np.stack([planner.sample(x).position for x in t])
    gap = np.linalg.norm(positions[:, 0] - positions[:, 1], axis=1)
    assert np.min(gap) >= 2 * RADIUS_M + planner.config.inter_agent_margin_m - 0.05


def test_registry_and_config_errors(forest):
    assert available_planners()[0] == "pipeline"
    assert {"pipeline", "olfati_saber"} <= set(available_planners())
    for name in available_planners():
        assert load_planner_config(name).planner == name  # every shipped config file validates
    with pytest.raises(ConfigError, match="resolution_m"):
        load_planner_config("pipeline", {"resolution_m": -1.0})
    with pytest.raises(ConfigError, match="bogus"):
        load_planner_config("pipeline", {"bogus": 1})
    with pytest.raises(ValueError, match="unknown planner"):
        make_planner("nope", forest, count=1)


def test_update_budget_spreads_replans_over_updates(forest):
    """With a tiny budget each update replans one agent (the first always runs); the rest keep their plan
    (a hold) and are queued, and every agent gets its plan within N updates."""
    planner = make_planner("pipeline", forest, count=4)
    planner.set_update_budget(1e-6)
    start = np.array([[-9.0, y, 1.5] for y in (-6.0, -2.0, 2.0, 6.0)])
    goal = start + np.array([18.0, 0.0, 0.0])
    replanned = []
    for k in range(4):
        update = planner.update(planning_inputs(0.1 * k, start, goal))
        replanned.append(np.flatnonzero(update.replanned).tolist())
    assert [len(r) for r in replanned] == [1, 1, 1, 1]
    assert sorted(agent for r in replanned for agent in r) == [0, 1, 2, 3]  # each exactly once, none starved
    assert np.all(update.status == PlanStatus.TRACKING)
    with pytest.raises(ValueError, match="budget"):
        planner.set_update_budget(0.0)


def test_culled_conflict_check_equals_the_all_pairs_check():
    """The swept-box cull only skips pairs that cannot conflict: the result equals comparing every pair."""
    bounds = AxisAlignedBox(np.array([-10.0, -10.0, 0.0]), np.array([10.0, 10.0, 3.0]))
    n = 16
    planner = make_planner("pipeline", World(bounds=bounds), count=n)
    rng = np.random.default_rng(4)
    start = np.column_stack([rng.uniform(-8, 8, n), rng.uniform(-8, 8, n), np.full(n, 1.5)])
    goal = start[rng.permutation(n)] + np.array([0.0, 0.0, 0.3])
    planner.update(planning_inputs(0.0, start, goal))
    for agent in range(n):  # straight crossing flights that ignore each other (some must conflict)
        waypoints = np.stack([start[agent], goal[agent]])
        coefficients = minimum_jerk_from_state(waypoints, np.array([6.0]), np.zeros(3), np.zeros(3))
        planner._bank.set(agent, Polynomial(coefficients, np.array([0.5, 6.5])))
    inputs = planning_inputs(1.0, start, goal)
    checked = 0
    for stationary in (np.zeros(n, dtype=bool), rng.random(n) < 0.3):
        culled = planner._conflicts(inputs, stationary, start)
        times = planner._horizon(1.0)
        positions = planner._bank.positions(times)
        gap = np.sum(np.square(positions[:, :, None] - positions[:, None, :]), axis=-1)  # (T, N, N)
        limit = np.square(2 * RADIUS_M + planner.config.inter_agent_margin_m)
        index = np.arange(n)
        yields = (index[None, :] < index[:, None]) | stationary[None, :]
        soon = (times - 1.0 < planner.config.yield_window_s)[:, None, None]
        close = (gap < limit) & (yields[None] | soon)
        expected = np.any(close[1:], axis=0) & ~(gap[0] < limit) & (index[:, None] != index[None, :])
        np.testing.assert_array_equal(culled, expected)
        checked += int(expected.sum())
    assert checked > 0  # the crossing plans do give conflicts to find


def test_prepare_builds_the_grid_the_first_update_uses(forest):
    """The server prepares the planner before its loops start, so the first update does not build the grid."""
    planner = make_planner("pipeline", forest, count=2)
    assert planner.grid is None
    planner.prepare(np.full(2, RADIUS_M))
    grid = planner.grid
    assert grid is not None
    assert grid.inflation_m == pytest.approx(RADIUS_M + planner.config.safety_margin_m)
    planner.update(planning_inputs(0.0, [[-8.0, 0.0, 1.5], [-8.0, 2.0, 1.5]], [[8.0, 0.0, 1.5], [8.0, 2.0, 1.5]]))
    assert planner.grid is grid  # not rebuilt
    planner.prepare(np.full(2, 2 * RADIUS_M))  # larger agents: a new, more inflated grid
    assert planner.grid is not grid and planner.grid.inflation_m > grid.inflation_m
