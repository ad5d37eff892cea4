"""The reference-trajectory interface and per-agent offsets.

A reference maps time [s] to a `TrajectorySample`. `sample(t)` takes a scalar or an
array of times of shape S and returns arrays shaped S + (3,) (vectors) and S (yaw).
`for_agents` gives N agents the same trajectory shifted in space and/or time; its
`sample(t)` returns S + (N, 3) and S + (N,).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gcs.types import TrajectorySample


def vector3(value: ArrayLike, name: str) -> np.ndarray:
    """A finite (3,) float array, or ValueError naming `name`."""
    array = np.asarray(value, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be three finite numbers [m], got {value!r}")
    return array


def require(condition: bool, message: str) -> None:
    """Input check that survives `python -O` (STYLE 7: never assert for input checks)."""
    if not condition:
        raise ValueError(message)


def constant_sample(position: np.ndarray, yaw_rad: float, times: np.ndarray) -> TrajectorySample:
    """A motionless sample of `position` (..., 3) broadcast over `times` (S)."""
    shape = np.broadcast_shapes((*times.shape, 3), position.shape)
    zeros = np.zeros(shape)
    return TrajectorySample(
        position=np.broadcast_to(position, shape).copy(),
        velocity=zeros,
        acceleration=zeros.copy(),
        yaw=np.full(shape[:-1], float(yaw_rad)),
        yaw_rate=np.zeros(shape[:-1]),
        jerk=zeros.copy(),
    )


class Reference(ABC):
    """A trajectory in time for one agent (or for all agents alike)."""

    def sample(self, t: float | ArrayLike) -> TrajectorySample:
        """Reference at time(s) `t` [s], arrays shaped t.shape + (3,) and t.shape."""
        times = np.asarray(t, dtype=float)
        require(bool(np.all(np.isfinite(times))), "reference times must be finite")
        return self._sample(times)

    @abstractmethod
    def _sample(self, t: np.ndarray) -> TrajectorySample:
        """`sample` on a float array of any shape."""

    @property
    def start_position(self) -> np.ndarray:
        """Position at t = 0 [m; ENU] (3,): where to place a vehicle before flying it."""
        return self.sample(0.0).position

    def for_agents(
        self, position_offsets: ArrayLike | None = None, time_offsets_s: ArrayLike | None = None
    ) -> AgentReference:
        """N copies of this reference, agent i at P(t + dt_i) + offset_i.

        Args:
            position_offsets: [m; ENU] (N, 3).
            time_offsets_s: [s] (N,), e.g. phases along a circle.
        """
        if position_offsets is None and time_offsets_s is None:
            raise ValueError("give position_offsets (N, 3) and/or time_offsets_s (N,)")
        offsets = None if position_offsets is None else np.asarray(position_offsets, dtype=float)
        delays = None if time_offsets_s is None else np.asarray(time_offsets_s, dtype=float)
        if offsets is not None and (offsets.ndim != 2 or offsets.shape[1] != 3):
            raise ValueError(f"position_offsets must be shaped (N, 3), got {offsets.shape}")
        if delays is not None and delays.ndim != 1:
            raise ValueError(f"time_offsets_s must be shaped (N,), got {delays.shape}")
        count = offsets.shape[0] if offsets is not None else delays.shape[0]  # type: ignore[union-attr]
        offsets = np.zeros((count, 3)) if offsets is None else offsets
        delays = np.zeros(count) if delays is None else delays
        if offsets.shape[0] != delays.shape[0]:
            raise ValueError(f"{offsets.shape[0]} position offsets but {delays.shape[0]} time offsets")
        return AgentReference(self, offsets, delays)


@dataclass(frozen=True, eq=False)
class AgentReference:
    """A reference shared by N agents, each shifted by a position and a time offset.

    Attributes:
        base: the single-agent reference.
        position_offsets: [m; ENU] (N, 3).
        time_offsets_s: [s] (N,).
    """

    base: Reference
    position_offsets: np.ndarray
    time_offsets_s: np.ndarray

    @property
    def count(self) -> int:
        return int(self.position_offsets.shape[0])

    def sample(self, t: float | ArrayLike) -> TrajectorySample:
        """Reference of every agent at time(s) `t` [s]: arrays t.shape + (N, 3) and t.shape + (N,)."""
        times = np.asarray(t, dtype=float)
        shifted = self.base.sample(times[..., None] + self.time_offsets_s)
        return dataclasses.replace(shifted, position=shifted.position + self.position_offsets)

    @property
    def start_position(self) -> np.ndarray:
        """Positions at t = 0 [m; ENU] (N, 3)."""
        return self.sample(0.0).position
