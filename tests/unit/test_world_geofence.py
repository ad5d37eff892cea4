"""Geofence: box and polygon containment, margins and rejection reasons."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.virtual_world.geofence import Geofence

pytestmark = pytest.mark.unit

# An L-shaped (non-convex) room: the square [0, 10]^2 without its north-east quarter.
L_SHAPE = [(0.0, 0.0), (10.0, 0.0), (10.0, 5.0), (5.0, 5.0), (5.0, 10.0), (0.0, 10.0)]


def test_box_contains_and_reason():
    fence = Geofence.box((-20.0, -20.0, 0.0), (20.0, 20.0, 4.0))
    points = np.array([[0.0, 0.0, 1.5], [25.0, 0.0, 1.5], [20.0, -20.0, 4.0], [0.0, 0.0, -0.1]])
    np.testing.assert_array_equal(fence.contains(points), [True, False, True, False])
    assert fence.rejection_reason(points[0], "goal") is None
    assert fence.rejection_reason(points[1], "goal") == "goal (25.0, 0.0, 1.5) is outside the geofence: x above 20.0 m"
    reason = fence.rejection_reason(np.array([-21.0, 0.0, 5.0]))
    assert reason is not None and "x below -20.0 m" in reason and "z above 4.0 m" in reason


def test_polygon_contains_matches_l_shape(rng):
    fence = Geofence.polygon(L_SHAPE, 0.0, 3.0)
    points = np.column_stack([rng.uniform(-2.0, 12.0, (2000, 2)), rng.uniform(-1.0, 4.0, 2000)])
    x, y, z = points.T
    in_square = (x >= 0) & (x <= 10) & (y >= 0) & (y <= 10)
    expected = in_square & ~((x > 5) & (y > 5)) & (z >= 0) & (z <= 3)
    np.testing.assert_array_equal(fence.contains(points), expected)


def test_polygon_orientation_does_not_matter(rng):
    points = np.column_stack([rng.uniform(-2.0, 12.0, (500, 2)), np.full(500, 1.0)])
    forward = Geofence.polygon(L_SHAPE, 0.0, 3.0)
    backward = Geofence.polygon(L_SHAPE[::-1], 0.0, 3.0)
    np.testing.assert_array_equal(forward.contains(points), backward.contains(points))


def test_polygon_reason_names_the_polygon_and_height():
    fence = Geofence.polygon(L_SHAPE, 0.0, 3.0)
    reason = fence.rejection_reason(np.array([8.0, 8.0, 3.5]), "waypoint 2")
    assert reason is not None
    assert reason.startswith("waypoint 2 (8.0, 8.0, 3.5) is outside the geofence:")
    assert "outside the geofence polygon" in reason and "z above 3.0 m" in reason


def test_margin_is_signed_distance_to_the_boundary():
    fence = Geofence.polygon(L_SHAPE, 0.0, 3.0)
    points = np.array([[2.0, 2.0, 1.5], [8.0, 2.0, 2.5], [7.0, 6.0, 1.5], [11.0, -1.0, 1.5], [2.0, 2.0, 5.0]])
    # inside: 1.5 to floor and ceiling; 0.5 to the ceiling; in the notch, 1 above its south wall;
    # sqrt(2) from the corner (10, 0); 2 above the ceiling.
    np.testing.assert_allclose(fence.margin_m(points), [1.5, 0.5, -1.0, -np.sqrt(2.0), -2.0])
    box = Geofence.box((0.0, 0.0, 0.0), (10.0, 10.0, 4.0))
    np.testing.assert_allclose(box.margin_m(np.array([[1.0, 5.0, 2.0], [13.0, 14.0, 2.0]])), [1.0, -5.0])


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        ([(0.0, 0.0), (1.0, 0.0)], "at least 3"),
        ([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)], "no area"),
        ([(0.0, 0.0), (4.0, 2.0), (4.0, 0.0), (0.0, 3.0)], "cross"),
    ],
)
def test_bad_polygons_are_rejected(vertices, message):
    with pytest.raises(ValueError, match=message):
        Geofence.polygon(vertices, 0.0, 3.0)


def test_heights_must_be_ordered():
    with pytest.raises(ValueError, match="above z_min_m"):
        Geofence.polygon(L_SHAPE, 3.0, 3.0)
