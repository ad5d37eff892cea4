"""Reference trajectories: derivatives match finite differences, shapes, waypoints, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.references import (
    Circle,
    Helix,
    Lemniscate,
    MinimumJerk,
    available_references,
    make_reference,
)

pytestmark = pytest.mark.unit

FINITE_DIFFERENCE_STEP_S = 1e-4
SAMPLE_TIMES_S = np.array([0.37, 1.1, 2.45, 3.3, 4.9, 7.25])

REFERENCES = {
    "hover": {"position": (1.0, -2.0, 1.5), "yaw_rad": 0.4},
    "step": {"initial_position": (0, 0, 1), "final_position": (1, 2, 1.5), "step_time_s": 10.0},
    "circle fixed yaw": {"radius_m": 1.5, "max_acceleration_m_s2": 13.5, "ramp_time_s": 3.0},
    "circle tangent": {"radius_m": 1.0, "speed_m_s": 2.0, "yaw_mode": "tangent", "clockwise": True},
    "circle centre": {"radius_m": 2.0, "angular_rate_rad_s": 0.8, "yaw_mode": "centre", "start_angle_rad": 1.0},
    "helix": {"radius_m": 1.2, "speed_m_s": 1.5, "climb_rate_m_s": 0.3, "ramp_time_s": 2.0},
    "lemniscate": {"amplitude_x_m": 2.0, "amplitude_y_m": 1.0, "period_s": 6.0, "yaw_mode": "tangent"},
    "minimum_jerk": {
        "waypoints": [(0, 0, 1), (1, 0.5, 1.2), (2, -1, 1.0), (2.5, 0, 2.0)],
        "segment_times_s": [1.5, 2.0, 1.8],
        "start_time_s": 0.2,
    },
}
NAMES = {"circle fixed yaw": "circle", "circle tangent": "circle", "circle centre": "circle"}


def _build(label: str):
    return make_reference(NAMES.get(label, label), **REFERENCES[label])


def _central_difference(f, t: np.ndarray) -> np.ndarray:
    h = FINITE_DIFFERENCE_STEP_S
    return (f(t + h) - f(t - h)) / (2 * h)


def test_every_registered_reference_is_covered():
    assert {NAMES.get(label, label) for label in REFERENCES} == set(available_references())


@pytest.mark.parametrize("label", list(REFERENCES))
def test_derivatives_are_finite_differences_of_position(label):
    reference = _build(label)
    s = reference.sample(SAMPLE_TIMES_S)
    np.testing.assert_allclose(
        s.velocity, _central_difference(lambda t: reference.sample(t).position, SAMPLE_TIMES_S), atol=1e-5
    )
    np.testing.assert_allclose(
        s.acceleration, _central_difference(lambda t: reference.sample(t).velocity, SAMPLE_TIMES_S), atol=1e-5
    )
    np.testing.assert_allclose(
        s.jerk, _central_difference(lambda t: reference.sample(t).acceleration, SAMPLE_TIMES_S), atol=1e-4
    )
    h = FINITE_DIFFERENCE_STEP_S
    yaw_change = reference.sample(SAMPLE_TIMES_S + h).yaw - reference.sample(SAMPLE_TIMES_S - h).yaw
    wrapped = np.angle(np.exp(1j * yaw_change)) / (2 * h)
    np.testing.assert_allclose(s.yaw_rate, wrapped, atol=1e-5)


@pytest.mark.parametrize("label", list(REFERENCES))
def test_sample_shapes_scalar_array_and_agents(label):
    reference = _build(label)
    scalar = reference.sample(1.0)
    assert scalar.position.shape == (3,) and scalar.yaw.shape == ()
    grid = reference.sample(np.zeros((4, 2)))
    assert grid.position.shape == (4, 2, 3) and grid.jerk.shape == (4, 2, 3) and grid.yaw_rate.shape == (4, 2)
    offsets = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.5]])
    agents = reference.for_agents(position_offsets=offsets, time_offsets_s=[0.0, 0.5, 1.0])
    sample = agents.sample(2.0)
    assert sample.position.shape == (3, 3) and sample.yaw.shape == (3,)
    np.testing.assert_allclose(sample.position[1], reference.sample(2.5).position + offsets[1])
    np.testing.assert_allclose(sample.velocity[2], reference.sample(3.0).velocity)
    assert agents.sample(np.array([0.0, 1.0])).position.shape == (2, 3, 3)


def test_gestelt_circle_speed_and_rate():
    circle = Circle(radius_m=1.5, max_acceleration_m_s2=13.5, ramp_time_s=3.0)
    assert circle.speed == pytest.approx(4.5)
    assert abs(circle.rate_rad_s) == pytest.approx(3.0)
    cruise = circle.sample(np.linspace(3.0, 6.0, 7))
    np.testing.assert_allclose(np.linalg.norm(cruise.velocity, axis=-1), 4.5)
    np.testing.assert_allclose(np.linalg.norm(cruise.acceleration, axis=-1), 13.5)
    np.testing.assert_allclose(np.linalg.norm(cruise.jerk, axis=-1), 4.5 * 9.0)


def test_ramped_circle_starts_at_rest_without_a_kick():
    circle = Circle(radius_m=1.5, max_acceleration_m_s2=13.5, ramp_time_s=3.0, centre=(0, 0, 2))
    start = circle.sample(np.array([-1.0, 0.0]))
    np.testing.assert_allclose(start.position, [[1.5, 0.0, 2.0]] * 2)
    for array in (start.velocity, start.acceleration, start.jerk):
        np.testing.assert_allclose(array, 0.0, atol=1e-12)
    np.testing.assert_allclose(circle.start_position, [1.5, 0.0, 2.0])
    # Through the ramp the acceleration stays below the cruise value (a smooth spin-up).
    ramp = circle.sample(np.linspace(0.0, 3.0, 301))
    assert np.max(np.linalg.norm(ramp.acceleration, axis=-1)) <= 13.5 + 1e-9


def test_circle_needs_exactly_one_speed():
    with pytest.raises(ValueError, match="exactly one"):
        Circle(radius_m=1.0)
    with pytest.raises(ValueError, match="exactly one"):
        Circle(radius_m=1.0, speed_m_s=1.0, angular_rate_rad_s=1.0)
    with pytest.raises(ValueError, match="positive"):
        Circle(radius_m=1.0, speed_m_s=-1.0)
    with pytest.raises(ValueError, match="radius_m"):
        Circle(radius_m=0.0, speed_m_s=1.0)


@settings(max_examples=30, deadline=None)
@given(
    radius=st.floats(0.2, 5.0),
    speed=st.floats(0.1, 6.0),
    t=st.floats(0.0, 30.0),
    clockwise=st.booleans(),
)
def test_circle_geometry(radius, speed, t, clockwise):
    circle = Circle(radius_m=radius, speed_m_s=speed, ramp_time_s=1.0, clockwise=clockwise, centre=(1, 2, 3))
    s = circle.sample(t)
    offset = s.position - np.array([1.0, 2.0, 3.0])
    assert np.linalg.norm(offset) == pytest.approx(radius)
    assert np.linalg.norm(s.velocity) <= speed + 1e-9
    assert abs(float(offset @ s.velocity)) <= 1e-9 * max(1.0, radius * speed)
    # Counter-clockwise seen from above unless asked otherwise.
    turning = np.cross(offset, s.velocity)[2]
    assert turning <= 1e-12 if clockwise else turning >= -1e-12


def test_helix_climbs_at_its_climb_rate_and_lemniscate_shape():
    helix = Helix(radius_m=1.0, speed_m_s=1.0, climb_rate_m_s=0.4, ramp_time_s=1.0)
    assert helix.sample(5.0).velocity[2] == pytest.approx(0.4)
    lemniscate = Lemniscate(amplitude_x_m=2.0, amplitude_y_m=0.5, period_s=4.0, ramp_time_s=0.0)
    path = lemniscate.sample(np.linspace(0.0, 4.0, 401)).position
    assert np.max(np.abs(path[:, 0])) == pytest.approx(2.0, rel=1e-3)
    assert np.max(np.abs(path[:, 1])) == pytest.approx(0.5, rel=1e-3)
    np.testing.assert_allclose(path[-1], path[0], atol=1e-9)
    with pytest.raises(ValueError, match="centre"):
        Lemniscate(yaw_mode="centre")


def test_tangent_yaw_faces_the_direction_of_travel():
    circle = Circle(radius_m=1.0, speed_m_s=1.0, yaw_mode="tangent", ramp_time_s=0.0)
    s = circle.sample(np.array([0.5, 2.0, 4.0]))
    heading = np.stack([np.cos(s.yaw), np.sin(s.yaw)], axis=-1)
    np.testing.assert_allclose(heading, s.velocity[:, :2] / np.linalg.norm(s.velocity[:, :2], axis=-1, keepdims=True))
    centre = Circle(radius_m=1.0, speed_m_s=1.0, yaw_mode="centre", ramp_time_s=0.0).sample(1.0)
    to_centre = -(centre.position[:2] - np.array([0.0, 0.0]))
    np.testing.assert_allclose([math.cos(centre.yaw), math.sin(centre.yaw)], to_centre / np.linalg.norm(to_centre))


def test_minimum_jerk_passes_through_waypoints_with_continuous_derivatives():
    params = REFERENCES["minimum_jerk"]
    trajectory = MinimumJerk(**params)
    knots = trajectory.knot_times_s
    np.testing.assert_allclose(knots, 0.2 + np.array([0.0, 1.5, 3.5, 5.3]))
    np.testing.assert_allclose(trajectory.sample(knots).position, np.asarray(params["waypoints"]), atol=1e-12)
    h = 1e-7
    for knot in knots[1:-1]:
        before, after = trajectory.sample(knot - h), trajectory.sample(knot + h)
        for name in ("position", "velocity", "acceleration", "jerk"):
            np.testing.assert_allclose(getattr(before, name), getattr(after, name), atol=1e-4)
    ends = trajectory.sample(np.array([knots[0], knots[-1]]))
    for array in (ends.velocity, ends.acceleration):
        np.testing.assert_allclose(array, 0.0, atol=1e-9)
    outside = trajectory.sample(np.array([-1.0, 100.0]))
    np.testing.assert_allclose(outside.position, np.asarray(params["waypoints"])[[0, -1]])
    np.testing.assert_allclose(outside.velocity, 0.0)


def test_single_segment_is_the_closed_form_minimum_jerk():
    trajectory = MinimumJerk(waypoints=[(0, 0, 0), (2, -1, 3)], segment_times_s=[4.0])
    tau = np.linspace(0.0, 1.0, 11)
    expected = (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[:, None] * np.array([2.0, -1.0, 3.0])
    np.testing.assert_allclose(trajectory.sample(4.0 * tau).position, expected, atol=1e-12)


def test_symmetric_midpoint_gives_the_one_segment_optimum():
    # The optimal rest-to-rest motion over 2T passes its midpoint at T, so fixing it there must not change
    # the optimum: the spline's interior conditions (C4 continuity) are the optimality conditions.
    one = MinimumJerk(waypoints=[(0, 0, 0), (2, 0, 0)], segment_times_s=[4.0])
    two = MinimumJerk(waypoints=[(0, 0, 0), (1, 0, 0), (2, 0, 0)], segment_times_s=[2.0, 2.0])
    times = np.linspace(0.0, 4.0, 41)
    np.testing.assert_allclose(two.sample(times).position, one.sample(times).position, atol=1e-12)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"waypoints": [(0, 0, 0)], "segment_times_s": []}, "M >= 1"),
        ({"waypoints": [(0, 0, 0), (1, 0, 0)], "segment_times_s": [1.0, 2.0]}, "one segment time"),
        ({"waypoints": [(0, 0, 0), (1, 0, 0)], "segment_times_s": [0.0]}, "positive"),
        ({"waypoints": [(0, 0), (1, 0)], "segment_times_s": [1.0]}, r"\(M \+ 1, 3\)"),
    ],
)
def test_minimum_jerk_rejects_bad_input(params, message):
    with pytest.raises(ValueError, match=message):
        MinimumJerk(**params)


def test_factory_rejects_unknown_names_and_parameters():
    with pytest.raises(ValueError, match="unknown reference 'square'"):
        make_reference("square")
    with pytest.raises(ValueError, match="radius"):
        make_reference("circle", radius=1.0, speed_m_s=1.0)
    with pytest.raises(ValueError, match="position"):
        make_reference("hover", position=(0, 0))
    with pytest.raises(ValueError, match="finite"):
        make_reference("hover").sample(float("nan"))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        make_reference("hover").for_agents(position_offsets=[1.0, 2.0, 3.0])
