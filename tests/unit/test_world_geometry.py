"""Obstacle primitives and World queries against independent analytic references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.primitives import Boxes, Cylinders, Spheres
from gcs.virtual_world.world import NO_OBSTACLE, OBSTACLE_KINDS, World

pytestmark = pytest.mark.unit

BOUNDS = AxisAlignedBox(np.array([-10.0, -10.0, 0.0]), np.array([10.0, 10.0, 6.0]))


def cylinder_reference(p, center, radius, z0, z1):
    """Signed distance to one capped cylinder, one point at a time."""
    rho = math.hypot(p[0] - center[0], p[1] - center[1])
    if rho <= radius and z0 <= p[2] <= z1:
        return -min(radius - rho, p[2] - z0, z1 - p[2])
    return math.hypot(max(rho - radius, 0.0), max(z0 - p[2], p[2] - z1, 0.0))


def box_reference(p, center, half, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # box frame -> world
    local = R.T @ (np.asarray(p) - center)
    if np.all(np.abs(local) <= half):
        return -float(np.min(half - np.abs(local)))
    return float(np.linalg.norm(local - np.clip(local, -half, half)))


@pytest.fixture
def world():
    return World(
        bounds=BOUNDS,
        cylinders=Cylinders(
            np.array([[0.0, 0.0], [4.0, -3.0]]), np.array([0.5, 0.3]), np.array([0.0, 1.0]), np.array([3.0, 2.0])
        ),
        boxes=Boxes(np.array([[-4.0, 3.0, 1.0]]), np.array([[1.0, 0.5, 1.0]]), np.array([math.radians(30.0)])),
        spheres=Spheres(np.array([[3.0, 4.0, 2.0]]), np.array([0.8])),
    )


def random_points(rng, count=400):
    return rng.uniform([-6.0, -6.0, -1.0], [6.0, 6.0, 5.0], (count, 3))


def test_cylinder_distance_matches_reference(rng, world):
    points = np.concatenate([random_points(rng), rng.uniform([-0.5, -0.5, 0.0], [0.5, 0.5, 3.0], (200, 3))])
    got = world.cylinders.signed_distance(points)
    for k in range(world.cylinders.count):
        args = (
            world.cylinders.center_xy_m[k],
            world.cylinders.radius_m[k],
            world.cylinders.z_min_m[k],
            world.cylinders.z_max_m[k],
        )
        expected = [cylinder_reference(p, *args) for p in points]
        np.testing.assert_allclose(got[:, k], expected, atol=1e-12)
    assert np.any(got[:, 0] < 0.0)


def test_box_distance_matches_reference(rng, world):
    boxes = world.boxes
    points = np.concatenate([random_points(rng), rng.uniform([-5.0, 2.0, 0.0], [-3.0, 4.0, 2.0], (200, 3))])
    expected = [box_reference(p, boxes.center_m[0], boxes.half_size_m[0], boxes.yaw_rad[0]) for p in points]
    np.testing.assert_allclose(boxes.signed_distance(points)[:, 0], expected, atol=1e-12)
    assert min(expected) < 0.0


def test_sphere_and_known_values(world):
    points = np.array([[3.0, 4.0, 2.0], [3.0, 4.0, 4.0], [2.0, 0.0, 1.5], [0.0, 0.0, 5.0], [0.0, 0.2, 1.5]])
    np.testing.assert_allclose(world.spheres.signed_distance(points[:2])[:, 0], [-0.8, 1.2])
    # beside the pillar: 2 - 0.5; above its top: 5 - 3; inside, 0.3 from the wall
    np.testing.assert_allclose(world.cylinders.signed_distance(points[2:])[:, 0], [1.5, 2.0, -0.3])


def test_world_distance_is_minimum_over_kinds(rng, world):
    points = random_points(rng)
    per_kind = np.concatenate(
        [
            world.cylinders.signed_distance(points),
            world.boxes.signed_distance(points),
            world.spheres.signed_distance(points),
        ],
        axis=1,
    )
    np.testing.assert_allclose(world.distance(points), per_kind.min(axis=1))
    inflation = 0.25
    np.testing.assert_array_equal(world.occupied(points, inflation_m=inflation), per_kind.min(axis=1) <= inflation)


def test_nearest_obstacle_points_lie_on_the_surface(rng, world):
    points = np.concatenate([random_points(rng), np.array([[0.0, 0.0, 1.5], [3.0, 4.0, 2.0], [-4.0, 3.0, 1.0]])])
    nearest = world.nearest_obstacle(points)
    np.testing.assert_allclose(world.distance(nearest.point_m), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(points - nearest.point_m, axis=1), np.abs(nearest.distance_m), atol=1e-9)
    assert set(nearest.kind.tolist()) == {0, 1, 2}
    assert OBSTACLE_KINDS[int(nearest.kind[-1])] == "box"


def test_empty_world_is_free_everywhere(rng):
    empty = World(bounds=BOUNDS)
    points = random_points(rng, 10)
    assert np.all(np.isinf(empty.distance(points)))
    assert not empty.occupied(points, inflation_m=1.0).any()
    assert np.all(empty.nearest_obstacle(points).kind == NO_OBSTACLE)
    assert np.all(np.isinf(empty.raycast(points, np.tile([1.0, 0.0, 0.0], (10, 1)))))


def test_ray_hits_match_analytic_distances(world):
    origins = np.array(
        [
            [-3.0, 0.0, 1.5],  # toward pillar 0 along +x: hits at 3 - 0.5
            [0.0, 0.0, 5.0],  # straight down onto the pillar top: 5 - 3
            [0.0, 0.2, 1.0],  # starts inside pillar 0
            [3.0, 0.0, 2.0],  # toward the sphere along +y: 4 - 0.8
            [-3.0, 0.0, 1.5],  # away from everything
            [-8.0, 0.0, 1.5],  # toward pillar 0 but beyond the max range
        ]
    )
    directions = np.array([[1, 0, 0], [0, 0, -1], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [1, 0, 0]], dtype=float)
    hits = world.raycast(origins, directions, max_range_m=7.0)
    np.testing.assert_allclose(hits[:4], [2.5, 2.0, 0.0, 3.2], atol=1e-12)
    assert np.isinf(hits[4]) and np.isinf(hits[5])


def test_ray_hits_a_turned_box_face():
    yaw = math.radians(30.0)
    boxes = Boxes(np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.5, 1.0]]), np.array([yaw]))
    world = World(bounds=BOUNDS, boxes=boxes)
    normal = np.array([math.cos(yaw), math.sin(yaw), 0.0])  # the box's +x face normal
    origin = np.array([0.0, 0.0, 1.0]) + 4.0 * normal
    np.testing.assert_allclose(world.raycast(origin[None], -normal[None]), [3.0], atol=1e-12)


def test_ray_hits_are_first_surface_points(rng, world):
    origins = random_points(rng, 300)
    origins = origins[world.distance(origins) > 0.0]
    centres = np.array([[0.0, 0.0, 1.5], [4.0, -3.0, 1.5], [-4.0, 3.0, 1.0], [3.0, 4.0, 2.0]])
    targets = centres[rng.integers(0, 4, origins.shape[0])] + rng.normal(scale=0.7, size=origins.shape)
    directions = targets - origins
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    hits = world.raycast(origins, directions)
    hit = np.isfinite(hits)
    assert 50 < hit.sum() < hit.size
    np.testing.assert_allclose(world.distance(origins[hit] + hits[hit, None] * directions[hit]), 0.0, atol=1e-9)
    # No obstacle is crossed before the reported hit (or anywhere along a miss, up to 20 m).
    fractions = np.linspace(0.0, 1.0, 200)[:-1]
    reach = np.where(hit, hits, 20.0)
    samples = origins[:, None, :] + (fractions[None, :, None] * reach[:, None, None]) * directions[:, None, :]
    assert np.all(world.distance(samples.reshape(-1, 3)) > -1e-9)
