"""World files: the shipped worlds load; bad files fail naming the file, field and reason; the forest generator."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from gcs.config_files import ConfigError
from gcs.virtual_world.generators import generate_forest
from gcs.virtual_world.world_file import available_worlds, load_world

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("name", available_worlds())
def test_every_shipped_world_loads(name):
    world = load_world(name)
    assert world.name == name
    if world.start_region is not None:
        corners = np.array([world.start_region.min_m, world.start_region.max_m])
        assert world.geofence.contains(corners).all()
        assert not world.occupied(corners).any()


def test_expected_worlds_are_shipped():
    assert {"forest", "epfl_pillar", "mocap_arena", "empty"} <= set(available_worlds())


def test_epfl_pillar_meets_drones_at_flight_height():
    world = load_world("epfl_pillar")
    assert world.cylinders.count == 1
    np.testing.assert_allclose(world.cylinders.center_xy_m[0], [10.0, 1.0])
    assert world.cylinders.radius_m[0] == pytest.approx(0.4)
    assert world.cylinders.z_max_m[0] - world.cylinders.z_min_m[0] == pytest.approx(20.0)
    # EPFL collision threshold: 0.739 m from the axis = 0.339 m outside the surface, at z = 5 m.
    assert world.distance(np.array([[10.0, 1.739, 5.0]]))[0] == pytest.approx(0.339)
    assert world.occupied(np.array([[10.0, 1.0, 0.5], [10.0, 1.0, 14.5]])).all()


def test_default_forest_has_demo_layout():
    world = load_world("forest")
    assert 25 <= world.cylinders.count <= 40
    assert world.start_region is not None and world.goal_region is not None
    assert world.start_region.max_m[0] < world.goal_region.min_m[0]


def test_forest_is_deterministic_and_keeps_its_gap():
    kwargs = dict(
        area_min_xy_m=(0.0, 0.0),
        area_max_xy_m=(15.0, 15.0),
        count=40,
        radius_range_m=(0.1, 0.4),
        height_range_m=(2.0, 5.0),
        min_gap_m=1.0,
        keep_out_circles=np.array([[2.0, 2.0, 2.0]]),
        keep_out_rectangles=np.array([[10.0, 10.0, 15.0, 15.0]]),
    )
    first = generate_forest(np.random.default_rng(3), **kwargs)
    again = generate_forest(np.random.default_rng(3), **kwargs)
    other = generate_forest(np.random.default_rng(4), **kwargs)
    np.testing.assert_array_equal(first.center_xy_m, again.center_xy_m)
    np.testing.assert_array_equal(first.z_max_m, again.z_max_m)
    assert not np.allclose(first.center_xy_m, other.center_xy_m)
    c, r = first.center_xy_m, first.radius_m
    gaps = np.linalg.norm(c[:, None] - c[None], axis=-1) - r[:, None] - r[None]
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() >= 1.0
    assert np.all(c - r[:, None] >= 0.0) and np.all(c + r[:, None] <= 15.0)
    assert np.all(np.linalg.norm(c - [2.0, 2.0], axis=1) >= 2.0 + r)
    assert not np.any(np.all(c + r[:, None] > 10.0, axis=1))
    assert np.all((r >= 0.1) & (r <= 0.4)) and np.all((first.z_max_m >= 2.0) & (first.z_max_m <= 5.0))


def test_forest_that_cannot_fit_says_so():
    with pytest.raises(ValueError, match="placed only"):
        generate_forest(
            np.random.default_rng(0),
            area_min_xy_m=(0.0, 0.0),
            area_max_xy_m=(5.0, 5.0),
            count=50,
            radius_range_m=(0.3, 0.3),
            height_range_m=(3.0, 3.0),
            min_gap_m=1.0,
            max_attempts=2000,
        )


GOOD = {
    "name": "test",
    "bounds": {"min_m": [0.0, 0.0, 0.0], "max_m": [10.0, 10.0, 4.0]},
    "obstacles": [{"type": "cylinder", "center_m": [5.0, 5.0], "radius_m": 0.3, "z_max_m": 4.0}],
}
FOREST = {
    "generator": "forest",
    "seed": 1,
    "area": {"min_m": [0.0, 0.0], "max_m": [10.0, 10.0]},
    "count": 5,
    "radius_m": 0.2,
    "height_m": 3.0,
    "min_gap_m": 0.5,
}


def write(tmp_path, data):
    path = tmp_path / "world.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_good_file_with_all_kinds_loads(tmp_path):
    data = dict(GOOD)
    data["obstacles"] = [
        *GOOD["obstacles"],
        {"type": "box", "center_m": [2.0, 2.0, 1.0], "size_m": [1.0, 2.0, 2.0], "yaw_deg": 45.0},
        {"type": "sphere", "center_m": [8.0, 8.0, 2.0], "radius_m": 0.5},
    ]
    data["generators"] = [{**FOREST, "density_per_m2": 0.05, "count": None}]
    data["geofence"] = {"type": "polygon", "vertices_m": [[0, 0], [10, 0], [5, 10]], "z_min_m": 0, "z_max_m": 3}
    world = load_world(write(tmp_path, data))
    assert (world.cylinders.count, world.boxes.count, world.spheres.count) == (1 + 5, 1, 1)
    np.testing.assert_allclose(world.boxes.half_size_m[0], [0.5, 1.0, 1.0])
    assert world.geofence.kind == "polygon"


@pytest.mark.parametrize(
    ("change", "field", "reason"),
    [
        ({"colour": "red"}, "colour", "Extra inputs are not permitted"),
        ({"obstacles": [{"type": "cone", "center_m": [0, 0, 0]}]}, "obstacles.0", "does not match any of the expected"),
        (
            {"obstacles": [{"type": "sphere", "center_m": [0, 0, 0], "radius_m": -1}]},
            "obstacles.0.sphere.radius_m",
            "greater than 0",
        ),
        (
            {"obstacles": [{"type": "cylinder", "center_m": [0, 0], "radius_m": 1, "z_min_m": 2, "z_max_m": 1}]},
            "obstacles.0.cylinder",
            "above z_min_m",
        ),
        ({"bounds": {"min_m": [0, 0, 0], "max_m": [10, -1, 4]}}, "bounds", "must be above min_m"),
        ({"start_region": {"min_m": [-5, 0, 0], "max_m": [1, 1, 1]}}, "(top level)", "start_region must lie inside"),
        ({"generators": [{**FOREST, "density_per_m2": 0.1}]}, "generators.0", "exactly one of count and density"),
        ({"generators": [{**FOREST, "count": 500}]}, "generators.0", "placed only"),
        (
            {"geofence": {"type": "polygon", "vertices_m": [[0, 0], [1, 1]], "z_min_m": 0, "z_max_m": 3}},
            "geofence",
            "at least 3",
        ),
    ],
)
def test_bad_files_name_file_field_and_reason(tmp_path, change, field, reason):
    path = write(tmp_path, {**GOOD, **change})
    with pytest.raises(ConfigError) as error:
        load_world(path)
    message = str(error.value)
    assert str(path) in message
    assert f"field '{field}'" in message
    assert reason in message


def test_unknown_world_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"known: .*forest"):
        load_world("no_such_world")
