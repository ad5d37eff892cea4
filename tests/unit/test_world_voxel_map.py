"""Voxel map: rasterisation, distance field against analytic distances, segment and trajectory collision."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.primitives import Boxes, Cylinders, Spheres
from gcs.virtual_world.voxel_map import OccupancyGrid, VoxelMap, rasterize
from gcs.virtual_world.world import World

pytestmark = pytest.mark.unit

RESOLUTION_M = 0.1


@pytest.fixture(scope="module")
def world():
    return World(
        bounds=AxisAlignedBox(np.array([0.0, 0.0, 0.0]), np.array([8.0, 6.0, 3.0])),
        cylinders=Cylinders(
            np.array([[2.0, 3.0], [5.0, 1.5]]), np.array([0.4, 0.25]), np.zeros(2), np.array([3.0, 2.0])
        ),
        boxes=Boxes(np.array([[5.5, 4.5, 1.0]]), np.array([[0.8, 0.4, 0.6]]), np.array([0.5])),
        spheres=Spheres(np.array([[3.5, 1.0, 1.5]]), np.array([0.5])),
    )


@pytest.fixture(scope="module")
def voxel_map(world):
    return VoxelMap.from_world(world, RESOLUTION_M)


def test_index_and_centre_helpers_round_trip(voxel_map):
    grid = voxel_map.grid
    assert grid.shape == (80, 60, 30)
    indices = np.array([[0, 0, 0], [79, 59, 29], [10, 20, 5]])
    centres = grid.centre_of(indices)
    np.testing.assert_allclose(centres[0], [0.05, 0.05, 0.05])
    np.testing.assert_array_equal(grid.index_of(centres), indices)
    assert grid.contains_index(indices).all()
    assert not grid.contains_index(np.array([[-1, 0, 0], [80, 0, 0]])).any()
    np.testing.assert_allclose(grid.centres_m()[10, 20, 5], centres[2])
    np.testing.assert_allclose(grid.extent.max_m, [8.0, 6.0, 3.0])


@pytest.mark.parametrize("inflation_m", [0.0, 0.3])
def test_rasterisation_is_the_analytic_centre_test(world, inflation_m):
    grid = rasterize(world, RESOLUTION_M, inflation_m=inflation_m)
    centres = grid.centres_m().reshape(-1, 3)
    expected = world.distance(centres) <= inflation_m
    np.testing.assert_array_equal(grid.occupied.reshape(-1), expected)
    conservative = rasterize(world, RESOLUTION_M, inflation_m=inflation_m, conservative=True)
    assert np.all(conservative.occupied >= grid.occupied) and conservative.occupied.sum() > grid.occupied.sum()


def test_distance_field_is_within_one_voxel_of_analytic(rng, world, voxel_map):
    centres = voxel_map.grid.centres_m().reshape(-1, 3)
    free = ~voxel_map.grid.occupied.reshape(-1)
    error = voxel_map.signed_distance_m.reshape(-1)[free] - world.distance(centres[free])
    assert np.abs(error).max() <= RESOLUTION_M
    # Off-lattice points, inside and outside, away from the grid faces (where the EDT sees no
    # boundary the analytic caps of floor-standing pillars are not walls of the map).
    points = rng.uniform([0.3, 0.3, 0.3], [7.7, 5.7, 2.7], (20000, 3))
    error = voxel_map.distance_at(points) - world.distance(points)
    assert np.abs(error).max() <= RESOLUTION_M
    assert np.abs(error).mean() < 0.3 * RESOLUTION_M


def test_distance_gradient_points_away_from_the_nearest_obstacle(rng, world, voxel_map):
    points = rng.uniform([0.3, 0.3, 0.3], [7.7, 5.7, 2.7], (3000, 3))
    nearest = world.nearest_obstacle(points)
    points = points[(nearest.distance_m > 0.3) & (nearest.distance_m < 1.5)]
    _, gradient = voxel_map.distance_and_gradient_at(points)
    away = points - world.nearest_obstacle(points).point_m
    away /= np.linalg.norm(away, axis=1, keepdims=True)
    cosine = np.sum(gradient * away, axis=1) / np.linalg.norm(gradient, axis=1)
    # Near the medial axis between two obstacles the nearest one flips within a voxel; elsewhere they agree.
    assert np.median(cosine) > 0.99 and np.mean(cosine > 0.9) > 0.97
    # and it is the derivative of distance_at (central differences, off the cell faces)
    step = 1e-5
    sample = points[:50]
    for axis in range(3):
        offset = np.zeros(3)
        offset[axis] = step
        numeric = (voxel_map.distance_at(sample + offset) - voxel_map.distance_at(sample - offset)) / (2 * step)
        np.testing.assert_allclose(gradient[:50, axis], numeric, atol=1e-4)


def test_segments_through_and_past_a_pillar(voxel_map):
    starts = np.array([[0.5, 3.0, 1.0], [0.5, 3.7, 1.0], [2.0, 0.3, 1.0], [2.0, 3.0, 2.9]])
    ends = np.array([[3.5, 3.0, 1.0], [3.5, 3.7, 1.0], [2.0, 2.3, 1.0], [2.0, 3.0, 2.9]])
    # through the pillar; 0.3 m clear of it; stops 0.3 m short; a zero-length segment inside it
    np.testing.assert_array_equal(voxel_map.grid.segments_collide(starts, ends), [True, False, False, True])
    assert voxel_map.grid.segments_collide(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)


def test_segment_collision_agrees_with_analytic_clearance(rng, world, voxel_map):
    starts = rng.uniform([0.3, 0.3, 0.3], [7.7, 5.7, 2.7], (2000, 3))
    ends = starts + rng.normal(scale=1.5, size=starts.shape)
    ends = np.clip(ends, [0.3, 0.3, 0.3], [7.7, 5.7, 2.7])
    fractions = np.linspace(0.0, 1.0, 400)
    dense = starts[:, None] + fractions[None, :, None] * (ends - starts)[:, None]
    clearance = world.distance(dense.reshape(-1, 3)).reshape(dense.shape[:2]).min(axis=1)
    collides = voxel_map.grid.segments_collide(starts, ends)
    half_diagonal = 0.5 * np.sqrt(3.0) * RESOLUTION_M
    assert np.all(collides[clearance < -half_diagonal])
    assert not np.any(collides[clearance > half_diagonal])
    assert collides.sum() > 100


def test_trajectory_first_collision_index(voxel_map):
    x = np.linspace(0.5, 3.5, 31)  # 0.1 m apart; the pillar spans x = 1.6 .. 2.4 at y = 3
    through = np.column_stack([x, np.full(31, 3.0), np.full(31, 1.0)])
    clear = np.column_stack([x, np.full(31, 3.8), np.full(31, 1.0)])
    index = voxel_map.grid.first_collision(np.stack([through, clear]))
    assert index[1] == -1
    assert through[index[0] + 1, 0] >= 1.55 and through[index[0], 0] <= 1.6
    np.testing.assert_array_equal(voxel_map.grid.trajectories_collide(np.stack([through, clear])), [True, False])
    single = voxel_map.grid.first_collision(np.array([[[2.0, 3.0, 1.0]], [[0.5, 0.5, 0.5]]]))
    np.testing.assert_array_equal(single, [0, -1])


def test_outside_the_grid_is_occupied_unless_told_otherwise(voxel_map):
    outside = np.array([[-1.0, 1.0, 1.0], [4.0, 4.0, 5.0]])
    assert voxel_map.occupied_at(outside).all()
    assert not voxel_map.occupied_at(outside, outside_occupied=False).any()


def test_grid_inflation_stays_inside_the_analytic_inflation(world):
    radius = 0.3
    grid = rasterize(world, RESOLUTION_M)
    inflated = grid.inflated(radius)
    analytic = rasterize(world, RESOLUTION_M, inflation_m=radius)
    assert np.all(inflated.occupied <= analytic.occupied)
    assert inflated.occupied.sum() > 0.8 * analytic.occupied.sum()
    assert grid.inflated(0.0) is grid


def test_empty_world_map_is_free_with_infinite_distance():
    world = World(bounds=AxisAlignedBox(np.zeros(3), np.array([2.0, 2.0, 1.0])))
    empty = VoxelMap.from_world(world, 0.25)
    assert not empty.grid.occupied.any()
    distance, gradient = empty.distance_and_gradient_at(np.array([[1.0, 1.0, 0.5]]))
    assert np.isinf(distance[0]) and np.all(gradient == 0.0)


def test_grid_validation():
    with pytest.raises(ValueError, match="resolution_m"):
        OccupancyGrid(np.zeros((2, 2, 2), dtype=bool), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="3D"):
        OccupancyGrid(np.zeros((2, 2), dtype=bool), np.zeros(3), 0.1)
