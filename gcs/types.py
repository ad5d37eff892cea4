"""Shared value types passed between the pure cores (simulator, control, planning).

Every array is shaped (N, ...) with one row per agent. Frames: world ENU, body FLU,
quaternions (w, x, y, z) body->world. These are frozen containers: the cores return
new ones instead of mutating.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRAVITY_M_S2 = 9.80665
"""Standard gravity [m/s^2]; world gravity vector is (0, 0, -GRAVITY_M_S2)."""

E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, slots=True)
class QuadState:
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

    def rows(self, index: slice | np.ndarray) -> QuadState:
        """The states of the agents selected by `index` (a slice, indices or a boolean mask)."""
        return QuadState(
            position=self.position[index],
            velocity=self.velocity[index],
            quaternion=self.quaternion[index],
            body_rates=self.body_rates[index],
            rotor_speeds=self.rotor_speeds[index],
        )

    @staticmethod
    def at_rest(position: np.ndarray, yaw_rad: np.ndarray | float = 0.0) -> QuadState:
        """N motionless vehicles at `position` (N, 3) with heading `yaw_rad` (N,) or scalar."""
        position = np.atleast_2d(np.asarray(position, dtype=float))
        n = position.shape[0]
        yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (n,))
        quaternion = np.zeros((n, 4))
        quaternion[:, 0] = np.cos(yaw / 2.0)
        quaternion[:, 3] = np.sin(yaw / 2.0)
        return QuadState(
            position=position.copy(),
            velocity=np.zeros((n, 3)),
            quaternion=quaternion,
            body_rates=np.zeros((n, 3)),
            rotor_speeds=np.zeros((n, 4)),
        )


@dataclass(frozen=True, slots=True)
class TrajectorySample:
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

    def rows(self, index: slice | np.ndarray) -> TrajectorySample:
        """The references of the agents selected by `index` (a slice, indices or a boolean mask)."""
        return TrajectorySample(
            position=self.position[index],
            velocity=self.velocity[index],
            acceleration=self.acceleration[index],
            yaw=self.yaw[index],
            yaw_rate=self.yaw_rate[index],
            jerk=self.jerk[index],
        )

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
class AttitudeTarget:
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

    def rows(self, index: slice | np.ndarray) -> AttitudeTarget:
        """The commands of the agents selected by `index` (a slice, indices or a boolean mask)."""
        return AttitudeTarget(
            thrust=self.thrust[index],
            quaternion=self.quaternion[index],
            body_rates=self.body_rates[index],
            acceleration=self.acceleration[index],
            torque=None if self.torque is None else self.torque[index],
        )
