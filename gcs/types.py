"""Shared value types passed between the pure cores (simulator, control, planning).

Every array is shaped (N, ...) with one row per agent. Frames: world ENU, body FLU,
quaternions (w, x, y, z) body->world. These are frozen containers: the cores return
new ones instead of mutating. Their array operations (select rows, copy, stack,
concatenate, apply a function to every array) are derived from the dataclass fields
(`ArrayFields`), so a new field is carried everywhere without another per-field copy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Self

import numpy as np

GRAVITY_M_S2 = 9.80665
"""Standard gravity [m/s^2]; world gravity vector is (0, 0, -GRAVITY_M_S2)."""

E3 = np.array([0.0, 0.0, 1.0])

_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


class ArrayFields:
    """Array operations of a frozen dataclass whose fields are all arrays (an optional field may be None).

    Every operation applies to each field in turn and builds a new value of the same type;
    a field that is None stays None (in `stack` and `concatenate`: None in all values or in none).
    """

    __slots__ = ()

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        names = _FIELD_NAMES.get(cls)
        if names is None:
            names = _FIELD_NAMES[cls] = tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]
        return names

    def map(self, function: Callable[[np.ndarray], np.ndarray]) -> Self:
        """A value with `function` applied to every array field."""
        fields: dict[str, Any] = {}
        for name in self.field_names():
            value = getattr(self, name)
            fields[name] = None if value is None else function(value)
        return type(self)(**fields)

    def rows(self, index: slice | np.ndarray) -> Self:
        """The rows selected by `index` (a slice, indices or a boolean mask) of every array."""
        return self.map(lambda value: value[index])

    def copy(self) -> Self:
        """A value owning copies of every array."""
        return self.map(np.copy)

    @classmethod
    def stack(cls, values: Sequence[Self], axis: int = 0) -> Self:
        """The values stacked along a new `axis` of every array (e.g. T samples (N, ...) -> (T, N, ...))."""
        return cls._join(values, lambda arrays: np.stack(arrays, axis=axis))

    @classmethod
    def concatenate(cls, values: Sequence[Self], axis: int = 0) -> Self:
        """The values joined along an existing `axis` of every array (e.g. groups of agents -> all agents)."""
        return cls._join(values, lambda arrays: np.concatenate(arrays, axis=axis))

    @classmethod
    def _join(cls, values: Sequence[Self], join: Callable[[list[np.ndarray]], np.ndarray]) -> Self:
        if not values:
            raise ValueError(f"no {cls.__name__} values to join")
        fields: dict[str, Any] = {}
        for name in cls.field_names():
            arrays = [getattr(value, name) for value in values]
            missing = sum(array is None for array in arrays)
            if missing and missing != len(arrays):
                raise ValueError(f"{cls.__name__}.{name} is None in some values and set in others")
            fields[name] = None if missing else join(arrays)
        return cls(**fields)


@dataclass(frozen=True, slots=True)
class QuadState(ArrayFields):
    """Physical state of N quadrotors.

    Attributes:
        position: [m; ENU world], shape (N, 3).
        velocity: [m/s; ENU world], shape (N, 3).
        quaternion: attitude, wxyz body(FLU)->world, unit norm, shape (N, 4).
        body_rates: angular velocity [rad/s; FLU body], shape (N, 3).
        rotor_speeds: rotor angular speeds [rad/s], >= 0, shape (N, 4).
    """

    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    body_rates: np.ndarray
    rotor_speeds: np.ndarray

    @property
    def count(self) -> int:
        return int(self.position.shape[0])

    @staticmethod
    def at_rest(
        position: np.ndarray, yaw_rad: np.ndarray | float = 0.0, rotor_speed_rad_s: np.ndarray | float = 0.0
    ) -> QuadState:
        """N motionless vehicles at `position` (N, 3) with heading `yaw_rad` (N,) or scalar.

        Every rotor spins at `rotor_speed_rad_s` [rad/s], (N,) or scalar: 0 on the ground, the
        hover speed for a start in the air.
        """
        position = np.atleast_2d(np.asarray(position, dtype=float))
        n = position.shape[0]
        yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (n,))
        quaternion = np.zeros((n, 4))
        quaternion[:, 0] = np.cos(yaw / 2.0)
        quaternion[:, 3] = np.sin(yaw / 2.0)
        rotor_speed = np.broadcast_to(np.asarray(rotor_speed_rad_s, dtype=float), (n,))
        return QuadState(
            position=position.copy(),
            velocity=np.zeros((n, 3)),
            quaternion=quaternion,
            body_rates=np.zeros((n, 3)),
            rotor_speeds=np.repeat(rotor_speed[:, None], 4, axis=1),
        )


@dataclass(frozen=True, slots=True)
class TrajectorySample(ArrayFields):
    """Reference for N agents at one instant (or one agent at many instants).

    Attributes:
        position: [m; ENU], shape (..., 3).
        velocity: [m/s; ENU], shape (..., 3).
        acceleration: [m/s^2; ENU], shape (..., 3).
        yaw: heading [rad; ENU, 0 = facing east, counter-clockwise positive], shape (...,).
        yaw_rate: [rad/s], shape (...,).
        jerk: [m/s^3; ENU], shape (..., 3); zeros when the reference does not provide it.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray = field(default_factory=lambda: np.zeros(()))
    jerk: np.ndarray = field(default_factory=lambda: np.zeros(()))

    def __post_init__(self) -> None:
        shape = self.position.shape[:-1]
        if self.yaw_rate.shape != shape:
            object.__setattr__(self, "yaw_rate", np.broadcast_to(self.yaw_rate, shape).copy())
        if self.jerk.shape != self.position.shape:
            object.__setattr__(self, "jerk", np.broadcast_to(self.jerk, self.position.shape).copy())

    @staticmethod
    def hold(position: np.ndarray, yaw_rad: np.ndarray | float = 0.0) -> TrajectorySample:
        """A motionless reference at `position` (N, 3)."""
        position = np.atleast_2d(np.asarray(position, dtype=float))
        shape = position.shape[:-1]
        return TrajectorySample(
            position=position.copy(),
            velocity=np.zeros_like(position),
            acceleration=np.zeros_like(position),
            yaw=np.broadcast_to(np.asarray(yaw_rad, dtype=float), shape).copy(),
        )


@dataclass(frozen=True, slots=True)
class AttitudeTarget(ArrayFields):
    """Command to the inner (attitude/rate) loop of N vehicles, as a controller outputs it.

    Attributes:
        thrust: collective thrust [N], shape (N,).
        quaternion: desired attitude, wxyz body->world, shape (N, 4).
        body_rates: feed-forward body rates [rad/s; FLU], shape (N, 3).
        acceleration: the acceleration setpoint it came from [m/s^2; ENU], shape (N, 3)
            (for logging and for position-target setpoints to PX4).
        torque: optional body torque [N m; FLU], shape (N, 3). When set (geometric
            controller), the inner loop applies it directly instead of its own attitude
            and rate loops.
    """

    thrust: np.ndarray
    quaternion: np.ndarray
    body_rates: np.ndarray
    acceleration: np.ndarray
    torque: np.ndarray | None = None
