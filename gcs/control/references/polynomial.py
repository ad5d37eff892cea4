"""Minimum-jerk piecewise polynomials through waypoints with given segment times.

Minimising ∫|jerk|^2 dt gives quintic segments (the Euler-Lagrange equation is
p^(6) = 0); with the interior waypoint positions fixed and their derivatives free, the
optimum is C^4 at the knots. So for M segments the 6M coefficients per axis solve one
linear system: each segment hits its two waypoints (2M rows), the start and the end are at
rest (velocity and acceleration zero, 4 rows), and derivatives 1..4 are continuous at
the M - 1 interior knots (4(M - 1) rows). Segments use normalised time u in [0, 1],
so d^n/dt^n = T_i^-n d^n/du^n, which keeps the system well conditioned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.references.base import Reference, require
from gcs.types import TrajectorySample

DEGREE = 5
COEFFICIENTS = DEGREE + 1
CONTINUOUS_DERIVATIVES = 4
"""Derivatives continuous at interior knots (1..4: velocity, acceleration, jerk, snap)."""


def monomial_derivative(u: np.ndarray, derivative: int, power: int) -> np.ndarray:
    """d^n/du^n u^k evaluated elementwise on u (any shape)."""
    if power < derivative:
        return np.zeros_like(u)
    return math.factorial(power) / math.factorial(power - derivative) * u ** (power - derivative)


def monomial_row(u: float, derivative: int) -> np.ndarray:
    """d^n/du^n of (1, u, ..., u^5) at u, shape (6,)."""
    return np.array([float(monomial_derivative(np.asarray(u), derivative, k)) for k in range(COEFFICIENTS)])


def minimum_jerk_coefficients(waypoints: np.ndarray, segment_times_s: np.ndarray) -> np.ndarray:
    """Quintic coefficients in normalised time, shape (M, 6, 3), for rest-to-rest motion.

    Args:
        waypoints: [m; ENU] (M + 1, 3).
        segment_times_s: durations T_i > 0 [s] (M,).
    """
    segments = segment_times_s.shape[0]
    size = COEFFICIENTS * segments
    A = np.zeros((size, size))
    b = np.zeros((size, 3))
    row = 0

    def block(segment: int) -> slice:
        return slice(COEFFICIENTS * segment, COEFFICIENTS * (segment + 1))

    for i in range(segments):
        A[row, block(i)] = monomial_row(0.0, 0)
        b[row] = waypoints[i]
        A[row + 1, block(i)] = monomial_row(1.0, 0)
        b[row + 1] = waypoints[i + 1]
        row += 2
    for derivative in (1, 2):
        A[row, block(0)] = monomial_row(0.0, derivative)
        A[row + 1, block(segments - 1)] = monomial_row(1.0, derivative)
        row += 2
    for i in range(segments - 1):
        for derivative in range(1, CONTINUOUS_DERIVATIVES + 1):
            A[row, block(i)] = monomial_row(1.0, derivative) / segment_times_s[i] ** derivative
            A[row, block(i + 1)] = -monomial_row(0.0, derivative) / segment_times_s[i + 1] ** derivative
            row += 1
    return np.linalg.solve(A, b).reshape(segments, COEFFICIENTS, 3)


@dataclass(frozen=True, eq=False)
class MinimumJerk(Reference):
    """Rest-to-rest minimum-jerk trajectory through `waypoints` (M + 1, 3) [m; ENU].

    Segment i lasts `segment_times_s[i]` [s]; the motion starts at `start_time_s`, holds
    the first waypoint before it and the last one after the end. Heading `yaw_rad` is fixed.
    """

    waypoints: ArrayLike = ((0.0, 0.0, 1.0), (1.0, 0.0, 1.0))
    segment_times_s: ArrayLike = (2.0,)
    start_time_s: float = 0.0
    yaw_rad: float = 0.0
    _coefficients: np.ndarray = field(init=False, repr=False, default_factory=lambda: np.zeros(0))
    _knots: np.ndarray = field(init=False, repr=False, default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        points = np.asarray(self.waypoints, dtype=float)
        times = np.asarray(self.segment_times_s, dtype=float)
        require(
            points.ndim == 2 and points.shape[1] == 3 and points.shape[0] >= 2,
            f"waypoints must be shaped (M + 1, 3) with M >= 1, got {points.shape}",
        )
        require(bool(np.all(np.isfinite(points))), "waypoints must be finite")
        require(
            times.shape == (points.shape[0] - 1,),
            f"need one segment time per segment: {points.shape[0] - 1}, got shape {times.shape}",
        )
        require(bool(np.all(times > 0.0) and np.all(np.isfinite(times))), "segment times must be positive [s]")
        require(math.isfinite(self.start_time_s), "start_time_s must be finite")
        object.__setattr__(self, "waypoints", points)
        object.__setattr__(self, "segment_times_s", times)
        object.__setattr__(self, "_coefficients", minimum_jerk_coefficients(points, times))
        object.__setattr__(self, "_knots", self.start_time_s + np.concatenate([[0.0], np.cumsum(times)]))

    @property
    def knot_times_s(self) -> np.ndarray:
        """Times at which the waypoints are reached [s] (M + 1,)."""
        return self._knots.copy()

    @property
    def end_time_s(self) -> float:
        return float(self._knots[-1])

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        durations = np.asarray(self.segment_times_s)
        segment = np.clip(np.searchsorted(self._knots, t, side="right") - 1, 0, durations.shape[0] - 1)
        T = durations[segment]
        u = np.clip((t - self._knots[segment]) / T, 0.0, 1.0)
        # Outside [start, end] hold the end waypoint with zero derivatives.
        moving = (t >= self._knots[0]) & (t <= self._knots[-1])
        coefficients = self._coefficients[segment]  # t.shape + (6, 3)
        derivatives = []
        for n in range(4):
            powers = np.stack([monomial_derivative(u, n, k) for k in range(COEFFICIENTS)], axis=-1)
            value = np.einsum("...k,...kd->...d", powers, coefficients) / T[..., None] ** n
            derivatives.append(value if n == 0 else np.where(moving[..., None], value, 0.0))
        shape = t.shape
        return TrajectorySample(
            position=derivatives[0],
            velocity=derivatives[1],
            acceleration=derivatives[2],
            yaw=np.full(shape, float(self.yaw_rad)),
            yaw_rate=np.zeros(shape),
            jerk=derivatives[3],
        )
