"""Per-agent log-odds maps: an observed pillar becomes occupied, the space before it free, behind it unknown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.local_map import LocalMaps, LogOddsParams
from gcs.virtual_world.primitives import Cylinders
from gcs.virtual_world.sensor import RangeSensor, cast
from gcs.virtual_world.voxel_map import VoxelMap
from gcs.virtual_world.world import World

pytestmark = pytest.mark.unit

RESOLUTION_M = 0.1
BOUNDS = AxisAlignedBox(np.array([-10.0, -10.0, 0.0]), np.array([10.0, 10.0, 4.0]))
# One pillar 3 m east of agent 0, whose surface faces the agent at x = 2.7 m.
WORLD = World(bounds=BOUNDS, cylinders=Cylinders(np.array([[3.0, 0.0]]), np.array([0.3]), [0.0], [4.0]))
SENSOR = RangeSensor.lidar(720, 9, vertical_fov_rad=math.radians(20.0), max_range_m=6.0)


def observe(maps, positions, scans=3):
    for _ in range(scans):
        maps = maps.integrate(cast(WORLD, SENSOR, positions))
    return maps


def points_for(*points):
    return np.array(points, dtype=float)[None]


def test_observed_pillar_is_occupied_and_the_space_before_it_free():
    position = np.array([[0.0, 0.0, 1.0]])
    maps = observe(LocalMaps.centred(position, (8.0, 8.0, 2.0), RESOLUTION_M), position)
    query = points_for([2.74, 0.0, 1.0], [1.5, 0.0, 1.0], [2.5, 0.0, 1.0], [3.8, 0.0, 1.0], [-2.0, 1.0, 1.0])
    p = maps.probability_at(query)[0]
    assert p[0] > 0.9  # the pillar's face
    assert p[1] < 0.3 and p[2] < 0.3  # free in front of it (3 misses: p = 0.23)
    assert p[3] == pytest.approx(0.5)  # hidden behind it: never observed
    assert p[4] < 0.3  # open space elsewhere in range
    np.testing.assert_array_equal(maps.occupied_at(query)[0], [True, False, False, False, False])
    assert maps.occupied_at(query, unknown_occupied=True)[0, 3]
    # clamped after many scans
    many = observe(maps, position, scans=20)
    assert many.log_odds.max() == pytest.approx(LogOddsParams().max_log_odds)
    assert many.log_odds.min() == pytest.approx(LogOddsParams().min_log_odds)


def test_agents_keep_separate_maps():
    positions = np.array([[0.0, 0.0, 1.0], [-8.5, 0.0, 1.0]])  # agent 1 is 11.5 m away: out of range
    maps = observe(LocalMaps.fixed(2, BOUNDS, RESOLUTION_M), positions)
    face = np.array([[[2.74, 0.0, 1.0]], [[2.74, 0.0, 1.0]]])
    p = maps.probability_at(face)[:, 0]
    assert p[0] > 0.9 and p[1] == pytest.approx(0.5)
    # agent 1 saw the free space around itself
    assert maps.probability_at(np.array([[[0.0, 5.0, 1.0]], [[-6.0, 0.0, 1.0]]]))[1, 0] < 0.3


def test_grid_for_a_planner_marks_the_pillar_face():
    position = np.array([[0.0, 0.0, 1.0]])
    maps = observe(LocalMaps.centred(position, (8.0, 8.0, 2.0), RESOLUTION_M), position)
    grid = maps.grid(0)
    occupied_centres = grid.centres_m()[grid.occupied]
    # every occupied voxel touches the pillar surface (within a voxel diagonal)
    assert len(occupied_centres) > 10
    assert np.all(np.abs(WORLD.distance(occupied_centres)) <= math.sqrt(3) * RESOLUTION_M)
    # a planner sees a blocked straight path through the pillar and a free one beside it
    starts, ends = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]), np.array([[3.5, 0.0, 1.0], [2.0, 2.0, 1.0]])
    np.testing.assert_array_equal(grid.segments_collide(starts, ends), [True, False])
    assert VoxelMap.from_grid(grid).distance_at(np.array([[1.5, 0.0, 1.0]]))[0] == pytest.approx(1.2, abs=0.15)


def test_recentring_keeps_what_stays_in_view():
    position = np.array([[0.0, 0.0, 1.0]])
    maps = observe(LocalMaps.centred(position, (8.0, 8.0, 2.0), RESOLUTION_M), position)
    moved = maps.recentred(np.array([[1.0, 0.52, 1.0]]))
    np.testing.assert_allclose(moved.origin_m[0], maps.origin_m[0] + [1.0, 0.5, 0.0], atol=1e-9)
    query = points_for([2.74, 0.0, 1.0], [1.5, 0.0, 1.0], [4.8, 0.0, 1.0], [-3.5, 0.0, 1.0])
    before, after = maps.probability_at(query)[0], moved.probability_at(query)[0]
    np.testing.assert_allclose(after[:2], before[:2])
    assert after[2] == pytest.approx(0.5)  # newly covered, unknown
    assert after[3] == pytest.approx(0.5)  # fell off the map


def test_scan_and_maps_must_agree_on_the_agents():
    maps = LocalMaps.centred(np.zeros((2, 3)), (2.0, 2.0, 2.0), 0.2)
    with pytest.raises(ValueError, match="agents"):
        maps.integrate(cast(WORLD, SENSOR, np.zeros((1, 3))))
    with pytest.raises(ValueError, match="hit_log_odds"):
        LogOddsParams(hit_log_odds=-1.0)
