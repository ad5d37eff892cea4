"""ENU/FLU <-> NED/FRD conversions: round trips and agreement with rotation matrices (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs import frames as f
from gcs import geometry as g

pytestmark = pytest.mark.unit

vectors = arrays(np.float64, (6, 3), elements=st.floats(-1e3, 1e3))
angles = arrays(np.float64, (6,), elements=st.floats(-10.0, 10.0))
quaternions = (
    arrays(np.float64, (6, 4), elements=st.floats(-1, 1))
    .filter(lambda q: bool(np.all(np.linalg.norm(q, axis=1) > 0.1)))
    .map(g.quat_normalize)
)
T_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
T_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def same_rotation(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(vectors)
def test_vector_round_trips(v):
    np.testing.assert_array_equal(f.ned_to_enu(f.enu_to_ned(v)), v)
    np.testing.assert_array_equal(f.frd_to_flu(f.flu_to_frd(v)), v)
    np.testing.assert_allclose(f.enu_to_ned(v), v @ T_NED_ENU.T)


@settings(max_examples=60, deadline=None)
@given(quaternions)
def test_quaternion_round_trip_and_matrix_form(q):
    q_ned = f.quat_enu_flu_to_ned_frd(q)
    same_rotation(f.quat_ned_frd_to_enu_flu(q_ned), q)
    assert np.all(q_ned[:, 0] >= 0.0)
    expected = T_NED_ENU @ g.quat_to_rotation(q) @ T_FLU_FRD
    np.testing.assert_allclose(g.quat_to_rotation(q_ned), expected, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(angles)
def test_yaw_round_trip_and_quaternion_consistency(yaw):
    back = f.yaw_ned_to_enu(f.yaw_enu_to_ned(yaw))
    np.testing.assert_allclose(np.cos(back), np.cos(yaw), atol=1e-9)
    np.testing.assert_allclose(np.sin(back), np.sin(yaw), atol=1e-9)
    # The heading of a level ENU attitude, converted, is the NED yaw of the converted quaternion.
    q_ned = f.quat_enu_flu_to_ned_frd(g.quat_from_yaw(yaw))
    yaw_ned = f.euler_frd_from_quat_ned(q_ned)[:, 2]
    np.testing.assert_allclose(np.cos(yaw_ned - f.yaw_enu_to_ned(yaw)), 1.0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(quaternions)
def test_euler_round_trip(q):
    pitch = f.euler_frd_from_quat_ned(q)[:, 1]
    q = q[np.abs(pitch) < np.radians(89.0)]  # ZYX angles are singular at +-90 degrees pitch
    same_rotation(f.quat_ned_from_euler_frd(f.euler_frd_from_quat_ned(q)), q)


@settings(max_examples=40, deadline=None)
@given(quaternions, vectors)
def test_body_rates_transform_like_vectors(q, w_flu):
    # A body vector expressed in the world is frame-independent: R_enu_flu w_flu == T^T R_ned_frd w_frd.
    world_enu = g.rotate(q, w_flu)
    world_ned = g.rotate(f.quat_enu_flu_to_ned_frd(q), f.flu_to_frd(w_flu))
    np.testing.assert_allclose(f.ned_to_enu(world_ned), world_enu, atol=1e-6)


def test_known_values():
    np.testing.assert_array_equal(f.enu_to_ned(np.array([1.0, 2.0, 3.0])), [2.0, 1.0, -3.0])
    assert f.yaw_enu_to_ned(0.0) == pytest.approx(math.pi / 2)  # facing east
    assert f.yaw_enu_to_ned(math.pi / 2) == pytest.approx(0.0)  # facing north
    # Level and facing east in ENU is level with NED yaw +90 degrees.
    level_east = f.quat_enu_flu_to_ned_frd(np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(level_east, [0.5**0.5, 0, 0, 0.5**0.5], atol=1e-12)
