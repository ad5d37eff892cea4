"""Rotation utilities: property-based checks against each other."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs import geometry as g
from gcs.types import GRAVITY_M_S2

pytestmark = pytest.mark.unit

quaternions = (
    arrays(np.float64, (5, 4), elements=st.floats(-1, 1))
    .filter(lambda q: bool(np.all(np.linalg.norm(q, axis=1) > 0.1)))
    .map(g.quat_normalize)
)


@settings(max_examples=50, deadline=None)
@given(quaternions)
def test_rotation_round_trip(q):
    R = g.quat_to_rotation(q)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    q2 = g.rotation_to_quat(R)
    np.testing.assert_allclose(np.abs(np.sum(q * q2, axis=1)), 1.0, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(quaternions, quaternions)
def test_product_composes_rotations(a, b):
    np.testing.assert_allclose(
        g.quat_to_rotation(g.quat_multiply(a, b)), g.quat_to_rotation(a) @ g.quat_to_rotation(b), atol=1e-12
    )


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (5, 3), elements=st.floats(-1.4, 1.4)))
def test_euler_round_trip(angles):
    q = g.quat_from_euler(angles[:, 0], angles[:, 1] * 1.0, angles[:, 2] * 2)
    np.testing.assert_allclose(
        g.euler_from_quat(q), np.stack([angles[:, 0], angles[:, 1], angles[:, 2] * 2], 1), atol=1e-9
    )


def test_flatness_map_hover_and_tilt():
    thrust, R = g.attitude_from_acceleration(
        np.array([[0.0, 0.0, 0.0], [GRAVITY_M_S2, 0.0, 0.0]]), np.array([0.3, 0.0])
    )
    np.testing.assert_allclose(thrust, [GRAVITY_M_S2, GRAVITY_M_S2 * np.sqrt(2)])
    np.testing.assert_allclose(g.yaw_from_quat(g.rotation_to_quat(R[:1])), [0.3], atol=1e-12)
    # Accelerating east means pitching forward (nose down) when facing east: body z tilts to +x.
    np.testing.assert_allclose(R[1, :, 2], [np.sqrt(0.5), 0.0, np.sqrt(0.5)], atol=1e-12)


def test_hat_vee():
    v = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(g.vee(g.hat(v)), v)
    np.testing.assert_allclose(g.hat(v)[0] @ np.array([0.0, 1.0, 0.0]), np.cross(v[0], [0.0, 1.0, 0.0]))
