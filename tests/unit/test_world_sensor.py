"""Simulated range sensor: ray layouts, hits against analytic values, attitude, noise, point clouds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.geometry import quat_from_euler, quat_from_yaw
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.primitives import Boxes, Cylinders
from gcs.virtual_world.sensor import RangeSensor, cast
from gcs.virtual_world.world import World

pytestmark = pytest.mark.unit

BOUNDS = AxisAlignedBox(np.array([-20.0, -20.0, 0.0]), np.array([20.0, 20.0, 5.0]))
PILLAR_DISTANCE_M = 4.0
PILLAR_RADIUS_M = 0.5


def pillar_world(center=(PILLAR_DISTANCE_M, 0.0)):
    return World(bounds=BOUNDS, cylinders=Cylinders(np.array([center]), np.array([PILLAR_RADIUS_M]), [0.0], [5.0]))


def test_lidar_layout():
    sensor = RangeSensor.lidar(8, 3, vertical_fov_rad=math.radians(20.0), max_range_m=12.0)
    assert (sensor.rows, sensor.columns, sensor.ray_count) == (3, 8, 24)
    d = sensor.directions_body.reshape(3, 8, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)
    np.testing.assert_allclose(np.degrees(np.arcsin(d[:, 0, 2])), [10.0, 0.0, -10.0], atol=1e-12)  # top row first
    np.testing.assert_allclose(d[1, 4], [1.0, 0.0, 0.0], atol=1e-12)  # azimuth 0 is body forward
    azimuth = np.degrees(np.arctan2(d[1, :, 1], d[1, :, 0]))
    np.testing.assert_allclose(np.diff(azimuth[1:]), 45.0)


def test_depth_camera_layout():
    sensor = RangeSensor.depth_camera(4, 2, horizontal_fov_rad=math.radians(90.0), vertical_fov_rad=math.radians(60.0))
    d = sensor.directions_body.reshape(2, 4, 3)
    assert np.all(d[..., 0] > 0.0)  # looks forward
    assert d[0, 0, 1] > 0.0 and d[0, -1, 1] < 0.0  # left of the image is body +y
    assert d[0, 0, 2] > 0.0 and d[1, 0, 2] < 0.0  # top of the image is up
    # the outermost pixel centres sit 3/4 of the way to the 45 degree edge of the image plane
    np.testing.assert_allclose(d[0, 0, 1] / d[0, 0, 0], 0.75 * math.tan(math.radians(45.0)))


def test_lidar_ring_hits_a_pillar_at_the_analytic_chord():
    sensor = RangeSensor.lidar(720, 1, max_range_m=10.0)
    scan = cast(pillar_world(), sensor, np.array([[0.0, 0.0, 2.0]]))
    azimuth = np.arctan2(sensor.directions_body[:, 1], sensor.directions_body[:, 0])
    # Ray at angle theta from the line to the axis, axis at distance d: t = d cos - sqrt(r^2 - d^2 sin^2).
    d, r = PILLAR_DISTANCE_M, PILLAR_RADIUS_M
    reach = r**2 - (d * np.sin(azimuth)) ** 2
    expected_hit = (reach >= 0.0) & (np.cos(azimuth) > 0.0)
    np.testing.assert_array_equal(scan.hit[0], expected_hit)
    expected = d * np.cos(azimuth[expected_hit]) - np.sqrt(reach[expected_hit])
    np.testing.assert_allclose(scan.ranges_m[0, expected_hit], expected, atol=1e-12)
    assert scan.ranges_m[0, np.argmin(np.abs(azimuth))] == pytest.approx(d - r)
    np.testing.assert_allclose(scan.ranges_m[0, ~expected_hit], 10.0)


def test_attitude_turns_the_rays():
    world = pillar_world(center=(0.0, PILLAR_DISTANCE_M))  # north of the agent
    camera = RangeSensor.depth_camera(5, 5, max_range_m=8.0)  # the centre pixel looks along body +x
    centre = 12
    level = cast(world, camera, np.array([[0.0, 0.0, 2.0]]))
    turned = cast(world, camera, np.array([[0.0, 0.0, 2.0]]), quat_from_yaw(np.array([math.pi / 2])))
    assert not level.hit[0, centre]
    assert turned.ranges_m[0, centre] == pytest.approx(PILLAR_DISTANCE_M - PILLAR_RADIUS_M)
    # pitched 90 degrees nose-down the camera looks at the ground, which is not an obstacle
    down = cast(
        world, camera, np.array([[0.0, 0.0, 2.0]]), quat_from_euler(np.zeros(1), np.full(1, math.pi / 2), np.zeros(1))
    )
    np.testing.assert_allclose(down.directions[0, centre], [0.0, 0.0, -1.0], atol=1e-12)


def test_depth_of_a_wall_facing_the_camera_is_constant():
    wall = Boxes(np.array([[3.1, 0.0, 2.0]]), np.array([[0.1, 5.0, 2.0]]), np.zeros(1))  # near face at x = 3
    world = World(bounds=BOUNDS, boxes=wall)
    camera = RangeSensor.depth_camera(16, 12, max_range_m=6.0)
    scan = cast(world, camera, np.array([[0.0, 0.0, 2.0]]))
    assert scan.hit.all()
    np.testing.assert_allclose(camera.depth_from_range(scan.ranges_m), 3.0, atol=1e-12)


def test_many_agents_point_cloud_lies_on_surfaces(rng):
    world = World(
        bounds=BOUNDS,
        cylinders=Cylinders(rng.uniform(-8, 8, (10, 2)), rng.uniform(0.2, 0.5, 10), np.zeros(10), np.full(10, 4.0)),
        boxes=Boxes(np.array([[0.0, 0.0, 1.0]]), np.array([[0.5, 0.5, 1.0]]), np.array([0.3])),
    )
    positions = rng.uniform([-9, -9, 0.5], [9, 9, 3.0], (20, 3))
    positions = positions[world.distance(positions) > 0.1]
    scan = cast(world, RangeSensor.lidar(90, 5), positions, quat_from_yaw(rng.uniform(-3, 3, len(positions))))
    points, agent = scan.point_cloud()
    assert points.shape[0] == scan.hit.sum() > 50
    np.testing.assert_allclose(world.distance(points), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(points - positions[agent], axis=1), scan.ranges_m[scan.hit], atol=1e-9)
    assert np.all(scan.ranges_m <= 10.0)


def test_range_noise_is_seeded_and_only_on_hits():
    world = pillar_world()
    sensor = RangeSensor.lidar(36, 1)
    position = np.array([[0.0, 0.0, 2.0]])
    clean = cast(world, sensor, position)
    first = cast(world, sensor, position, range_noise_std_m=0.02, rng=np.random.default_rng(1))
    again = cast(world, sensor, position, range_noise_std_m=0.02, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(first.ranges_m, again.ranges_m)
    assert not np.allclose(first.ranges_m[clean.hit], clean.ranges_m[clean.hit])
    np.testing.assert_array_equal(first.ranges_m[~clean.hit], clean.ranges_m[~clean.hit])
    with pytest.raises(ValueError, match="rng"):
        cast(world, sensor, position, range_noise_std_m=0.02)
