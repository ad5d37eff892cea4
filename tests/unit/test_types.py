"""The array operations of the value types, derived from their dataclass fields."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gcs.types import AttitudeTarget, QuadState, TrajectorySample

pytestmark = pytest.mark.unit


def _sample(n: int, offset: float) -> TrajectorySample:
    values = offset + np.arange(n * 3, dtype=float).reshape(n, 3)
    return TrajectorySample(values, values + 1, values + 2, values[:, 0], values[:, 1], values + 3)


def test_every_field_is_carried_by_every_operation():
    a, b = _sample(2, 0.0), _sample(2, 100.0)
    stacked = TrajectorySample.stack([a, b])
    joined = TrajectorySample.concatenate([a, b])
    for name in TrajectorySample.field_names():
        np.testing.assert_array_equal(getattr(stacked, name), np.stack([getattr(a, name), getattr(b, name)]))
        np.testing.assert_array_equal(getattr(joined, name), np.concatenate([getattr(a, name), getattr(b, name)]))
        np.testing.assert_array_equal(getattr(joined.rows(np.array([3, 0])), name), getattr(joined, name)[[3, 0]])
    assert TrajectorySample.field_names() == tuple(f.name for f in dataclasses.fields(TrajectorySample))
    assert stacked.jerk.shape == (2, 2, 3) and joined.jerk.shape == (4, 3)


def test_copy_owns_its_arrays():
    state = QuadState.at_rest(np.zeros((2, 3)), rotor_speed_rad_s=np.array([10.0, 20.0]))
    copy = state.copy()
    copy.position[0, 0] = 5.0
    assert state.position[0, 0] == 0.0
    np.testing.assert_array_equal(copy.rotor_speeds, [[10.0] * 4, [20.0] * 4])


def test_an_optional_field_is_none_in_all_values_or_in_none():
    def target(n: int, torque: bool) -> AttitudeTarget:
        return AttitudeTarget(np.ones(n), np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)),
                              np.ones((n, 3)) if torque else None)  # fmt: skip

    assert AttitudeTarget.concatenate([target(1, False), target(2, False)]).torque is None
    assert AttitudeTarget.concatenate([target(1, True), target(2, True)]).torque.shape == (3, 3)
    assert target(3, False).rows(slice(1, None)).torque is None
    with pytest.raises(ValueError, match="torque is None in some values"):
        AttitudeTarget.concatenate([target(1, True), target(1, False)])
    with pytest.raises(ValueError, match="no AttitudeTarget values"):
        AttitudeTarget.stack([])
