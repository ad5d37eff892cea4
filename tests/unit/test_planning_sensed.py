"""`pipeline` with `map: sensed`: agents plan on what their simulated sensor has seen (issue #3, Gestelt)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from gcs.cli import main
from gcs.config_files import ConfigError
from gcs.geometry import quat_from_yaw
from gcs.headless.scenario_file import load_scenario
from gcs.planning import PlanStatus, load_planner_config, make_planner
from gcs.planning.astar import SearchGrid
from gcs.planning.grid import PlanningGrid
from gcs.planning.sensed_grids import SensedGrids
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.primitives import Cylinders
from gcs.virtual_world.sensor import RangeSensor, cast
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world
from tests.unit.planning_helpers import RADIUS_M, planning_inputs

pytestmark = pytest.mark.unit

SENSOR_RANGE_M = 3.0
PILLAR_RADIUS_M = 0.3
SENSED = {"map": "sensed", "sensing": {"max_range_m": SENSOR_RANGE_M}, "max_speed_m_s": 1.5}
PLANNING_DT_S = 0.1


def _pillar_world() -> World:
    """A 20 x 6 x 3 m hall with one floor-to-ceiling pillar at the origin, right between start and goal."""
    bounds = AxisAlignedBox(np.array([-10.0, -3.0, 0.0]), np.array([10.0, 3.0, 3.0]))
    pillar = Cylinders(np.array([[0.0, 0.0]]), np.array([PILLAR_RADIUS_M]), np.array([0.0]), np.array([3.0]))
    return World(bounds=bounds, cylinders=pillar)


def _remaining(planner, agent, t):
    trajectory = planner.trajectory(agent)
    return trajectory.sample(np.arange(t, trajectory.end_time_s, 0.02))[0]


def test_unseen_obstacle_is_absent_then_sensed_and_cleared_by_the_inflation():
    world = _pillar_world()
    planner = make_planner("pipeline", world, SENSED, count=1)
    goal = [[8.0, 0.0, 1.5]]
    update = planner.update(planning_inputs(0.0, [[-8.0, 0.0, 1.5]], goal))
    assert update.status[0] == PlanStatus.TRACKING
    sensed = planner.sensed
    assert sensed is not None and not np.any(sensed.occupied)  # 8 m away, the sensor reaches 3 m
    # The plan goes straight through the pillar the agent has not seen.
    assert np.min(world.distance(_remaining(planner, 0, 0.0))) < 0.0

    # Fly the reference (perfect tracking, as a mocap-posed agent would report it) until the pillar is seen.
    t, replanned_at = 0.0, None
    flown = []
    while t < 20.0:
        t = round(t + PLANNING_DT_S, 6)
        position = planner.sample(t).position
        flown.append(position[0])
        update = planner.update(planning_inputs(t, position, goal))
        if np.any(sensed.occupied[0]):
            replanned_at = t
            break
    assert replanned_at is not None, "the pillar never came into view"
    assert update.replanned[0], "a trajectory through a newly sensed obstacle was not replanned"
    distance_when_seen = float(np.linalg.norm(flown[-1][:2]) - PILLAR_RADIUS_M)
    assert distance_when_seen <= SENSOR_RANGE_M + 1e-6
    # The map holds the pillar, and the new plan keeps the inflation from it, up to half a cell diagonal.
    inflation = RADIUS_M + planner.config.safety_margin_m
    half_diagonal = 0.5 * math.sqrt(3.0) * planner.config.resolution_m
    seen = sensed.base.centre_of(np.argwhere(sensed.occupied[0]))
    assert np.all(world.distance(seen) <= half_diagonal + 1e-9)
    assert np.min(world.distance(_remaining(planner, 0, t))) >= inflation - half_diagonal

    # Flying on: the agent reaches the goal without touching the pillar.
    for _ in range(300):
        t = round(t + PLANNING_DT_S, 6)
        position = planner.sample(t).position
        flown.append(position[0])
        update = planner.update(planning_inputs(t, position, goal))
        if update.status[0] == PlanStatus.REACHED:
            break
    assert update.status[0] == PlanStatus.REACHED
    assert np.min(world.distance(np.array(flown))) >= RADIUS_M


def _sensed_forest(agents: int, noise_m: float = 0.0) -> tuple[World, SensedGrids]:
    world = load_world("forest")
    known = World(bounds=world.bounds, geofence=world.geofence)
    base = PlanningGrid.build(known, resolution_m=0.2, inflation_m=0.0, min_altitude_m=0.3)
    sensor = RangeSensor.lidar(90, 12, vertical_fov_rad=math.radians(60.0), max_range_m=5.0)
    grids = SensedGrids(base, agents, 0.35, sensor, range_noise_std_m=noise_m, rng=np.random.default_rng(3))
    return world, grids


def test_sensed_map_marks_nothing_occupied_that_is_free_in_the_world(rng):
    world, grids = _sensed_forest(4)
    half_diagonal = 0.5 * math.sqrt(3.0) * grids.base.resolution_m
    blocked_before = np.zeros(grids.occupied.shape, dtype=bool)
    for _ in range(8):  # agents wander through the forest, turning
        position = rng.uniform([-9.0, -9.0, 0.5], [9.0, 9.0, 3.5], (4, 3))
        position = position[world.distance(position) > 0.2]
        if position.shape[0] < 4:
            continue
        newly = grids.sense(world, position, rng.uniform(-np.pi, np.pi, 4))
        blocked = grids.counts > 0
        # What sense() reports as newly blocked is exactly what turned blocked.
        np.testing.assert_array_equal(newly, np.flatnonzero(blocked & ~blocked_before & grids.base.free[None]))
        blocked_before = blocked
    assert grids.occupied.sum() > 200  # the agents did see pillars
    for agent in range(4):
        # Every occupied voxel holds obstacle surface: its centre is within half a voxel diagonal of an obstacle.
        centres = grids.base.centre_of(np.argwhere(grids.occupied[agent]))
        assert np.all(world.distance(centres) <= half_diagonal + 1e-9)
        # Every blocked cell is within the inflation of a real obstacle, up to the resolution: it is that close
        # to an occupied voxel's cube, and the surface point in that cube is at most one voxel diagonal farther.
        cells = np.argwhere(~grids.grid(agent).free & grids.base.free)
        assert np.all(world.distance(grids.base.centre_of(cells)) < grids.inflation_m + 2.0 * half_diagonal)


def test_incremental_grids_match_a_rebuild_from_the_maps(rng):
    world, grids = _sensed_forest(3)
    for step in range(6):
        position = np.column_stack([np.full(3, -9.0 + 3.0 * step), [-5.0, 0.0, 5.0], [1.0, 1.5, 2.0]])
        grids.sense(world, position, np.zeros(3))
        if step == 3:
            grids.set_inflation(0.45)  # a larger agent joined: everything re-inflated
    resolution = grids.base.resolution_m
    for agent in range(3):
        voxels = grids.base.centre_of(np.argwhere(grids.occupied[agent]))
        centres = grids.base.centre_of(np.argwhere(np.ones(grids.base.shape, dtype=bool)))
        # Brute force over the voxels near each centre: blocked when closer than the inflation to a voxel's cube.
        candidates = cKDTree(voxels).query_ball_point(centres, grids.inflation_m + resolution)
        near = np.zeros(len(centres), dtype=bool)
        for c, found in enumerate(candidates):
            if found:
                gap = np.maximum(np.abs(voxels[found] - centres[c]) - 0.5 * resolution, 0.0)
                near[c] = bool(np.any(np.einsum("vk,vk->v", gap, gap) < grids.inflation_m**2))
        expected = grids.base.free & ~near.reshape(grids.base.shape)
        grid = grids.grid(agent)
        np.testing.assert_array_equal(grid.free, expected)
        np.testing.assert_array_equal(grids.masks[agent], SearchGrid(expected, resolution)._mask)


def test_goal_inside_an_unsensed_obstacle_is_still_rejected():
    world = _pillar_world()
    planner = make_planner("pipeline", world, SENSED, count=1)
    update = planner.update(planning_inputs(0.0, [[-8.0, 0.0, 1.5]], [[0.0, 0.0, 1.5]]))
    assert update.status[0] == PlanStatus.REJECTED
    assert "inside an obstacle" in update.messages[0]
    assert not np.any(planner.sensed.occupied)


def test_sensed_map_config_is_validated():
    config = load_planner_config("pipeline", {"map": "sensed", "sensing": {"sensor": "depth_camera",
                                 "horizontal_fov_deg": 87.0, "vertical_fov_deg": 58.0}})  # fmt: skip
    assert config.sensing.range_sensor().ray_count == config.sensing.horizontal_rays * config.sensing.vertical_rays
    with pytest.raises(ConfigError, match="clearance_weight"):
        load_planner_config("pipeline", {"map": "sensed", "clearance_weight": 1.0})
    with pytest.raises(ConfigError, match="max_range_m"):
        load_planner_config("pipeline", {"map": "sensed", "sensing": {"max_range_m": -1.0}})


def test_compiled_integration_matches_the_local_map_reference(rng):
    world, grids = _sensed_forest(3, noise_m=0.05)
    reference = grids.maps
    for _ in range(5):
        position = rng.uniform([-9.0, -9.0, 0.5], [9.0, 9.0, 3.5], (3, 3))
        yaw = rng.uniform(-np.pi, np.pi, 3)
        state = grids.rng.bit_generator.state
        grids.sense(world, position, yaw)
        grids.rng.bit_generator.state = state  # the same noise for the reference scan
        scan = cast(world, grids.sensor, position, quat_from_yaw(yaw), range_noise_std_m=0.05, rng=grids.rng)
        reference = reference.integrate(scan)
        np.testing.assert_array_equal(grids.log_odds, reference.log_odds)
        np.testing.assert_array_equal(grids.occupied, reference.log_odds > reference.params.occupied_log_odds)
    assert np.any(grids.occupied) and np.any(grids.log_odds < 0.0)


@pytest.mark.slow
def test_forest_scenario_on_sensed_maps_reaches_every_goal_without_collisions(tmp_path):
    """`gcs scenario run` of the shipped scenario: collisions are counted against the true world."""
    name = "forest_6_agents_1p5_sensed"
    assert main(["scenario", "run", name, "--out", str(tmp_path), "--quiet"]) == 0
    metrics = json.loads((tmp_path / f"{name}_metrics.json").read_text())
    assert load_scenario(name).planner_config["map"] == "sensed"
    assert metrics["all_reached"], [a["final_status"] for a in metrics["per_agent"]]
    assert metrics["total_collisions"] == 0
    assert metrics["min_obstacle_clearance_m"] > 0.0
    assert len(metrics["per_agent"]) == 6


def test_compiled_prefix_sums_match_the_grid_reference(rng):
    from gcs.planning.sensed_compiled import summed_occupancy_kernel

    free = rng.random((7, 5, 4)) < 0.7
    grid = PlanningGrid(np.zeros(3), 1.0, free, np.zeros(free.shape), np.ones(free.shape, dtype=np.int32), 0.0)
    np.testing.assert_array_equal(summed_occupancy_kernel(free), grid.summed_occupancy())


def test_culling_obstacles_out_of_reach_gives_the_same_scan(rng):
    from gcs.planning.sensed_grids import within_reach

    world = load_world("forest")
    sensor = RangeSensor.lidar(60, 8, max_range_m=4.0)
    position = np.array([[-8.0, -8.0, 1.5], [-6.0, -7.0, 2.0]])
    nearby = within_reach(world, position, sensor.max_range_m)
    assert 0 < nearby.obstacle_count < world.obstacle_count
    full, culled = cast(world, sensor, position), cast(nearby, sensor, position)
    np.testing.assert_array_equal(culled.ranges_m, full.ranges_m)
    assert np.any(full.hit)


def test_the_server_planner_process_runs_the_sensed_map():
    """The server's child-process runner builds and updates `pipeline` with `map: sensed` like any planner."""
    import functools
    import time

    from gcs.app.assembly import make_planner_by_name
    from gcs.station.planner_runner import ProcessPlannerRunner

    maker = functools.partial(make_planner_by_name, "pipeline", "forest", SENSED, 2, 0)
    runner = ProcessPlannerRunner(maker, control_dt_s=0.04, horizon_s=1.0, update_budget_s=None)
    try:
        inputs = planning_inputs(0.0, [[-9.0, -6.0, 1.5], [-9.0, 6.0, 1.5]], [[9.0, 6.0, 1.5], [9.0, -6.0, 1.5]])
        runner.submit(inputs)
        deadline = time.monotonic() + 60.0
        result = None
        while result is None and time.monotonic() < deadline:
            result = runner.poll()
            time.sleep(0.01)
        assert result is not None and not isinstance(result, BaseException), result
        assert list(result.status) == [PlanStatus.TRACKING, PlanStatus.TRACKING]
        assert np.all(np.linalg.norm(runner.sample(0.5).position - inputs.position, axis=1) > 0.0)
    finally:
        runner.close()
