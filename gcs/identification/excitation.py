"""Excitation references for identification flights: rest-to-rest waypoints, chirps, circles flown in laps.

All are `gcs.control.references.Reference` subclasses with exact derivatives up to jerk, start
at rest at their first point and end at rest at their last one (so a manoeuvre begins and ends
in a hover):

- `RestToRest`: waypoints visited in turn, each move the quintic smoothstep
  s(u) = 10u^3 - 15u^4 + 6u^5 (zero velocity and acceleration at both ends), each point held;
- `Chirp`: P = c + e A w(t) sin(phi(t)), a linear chirp phi = 2 pi (f0 t + (f1 - f0) t^2 / (2 T))
  under a smoothstep taper w (rises over `taper_s`, falls over the last `taper_s`), derivatives
  by the product rule;
- `LapCircle`: `Circle` geometry with the phase rate ramped up from rest, held for whole laps
  and ramped down to rest, so it stops where it started (the rate profile is symmetric, theta(t)
  = Theta_end - theta_up(T_end - t) on the way down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.references.base import Reference, require
from gcs.control.references.curves import Circle, smoothstep_phase
from gcs.types import TrajectorySample

Derivatives = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""A scalar signal and its first three time derivatives, each of the sample shape."""


def smoothstep(u: np.ndarray) -> Derivatives:
    """s(u) = 10u^3 - 15u^4 + 6u^5 and its derivatives d^k s / du^k, u clipped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    inside = (u > 0.0) & (u < 1.0)
    return (
        10 * u**3 - 15 * u**4 + 6 * u**5,
        np.where(inside, 30 * u**2 - 60 * u**3 + 30 * u**4, 0.0),
        np.where(inside, 60 * u - 180 * u**2 + 120 * u**3, 0.0),
        np.where(inside, 60 - 360 * u + 360 * u**2, 0.0),
    )


def _sample(position: np.ndarray, v: np.ndarray, a: np.ndarray, j: np.ndarray, yaw: float) -> TrajectorySample:
    shape = position.shape[:-1]
    return TrajectorySample(position=position, velocity=v, acceleration=a, yaw=np.full(shape, float(yaw)),
                            yaw_rate=np.zeros(shape), jerk=j)


@dataclass(frozen=True, eq=False)
class RestToRest(Reference):
    """Visit `points` (K, 3) [m; ENU] in turn: hold each `hold_s`, move between them in `move_s` (scalar or (K-1,)).

    The motion starts by holding points[0] for `hold_s` and ends holding points[-1] from
    `duration_s` on.
    """

    points: ArrayLike = ((0.0, 0.0, 1.0), (1.0, 0.0, 1.0))
    move_s: ArrayLike = 2.0
    hold_s: float = 1.0
    yaw_rad: float = 0.0
    _knots: np.ndarray = field(init=False, repr=False, default_factory=lambda: np.zeros(0))
    _moves: np.ndarray = field(init=False, repr=False, default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=float)
        require(points.ndim == 2 and points.shape[1] == 3 and points.shape[0] >= 1, "points must be shaped (K, 3)")
        require(bool(np.all(np.isfinite(points))), "points must be finite [m]")
        moves = np.broadcast_to(np.asarray(self.move_s, dtype=float), (max(points.shape[0] - 1, 0),)).copy()
        require(bool(np.all(moves > 0)), "move_s must be positive [s]")
        require(self.hold_s >= 0 and math.isfinite(self.hold_s), "hold_s must be >= 0 [s]")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "_moves", moves)
        # Move i starts at knots[i] = (i + 1) hold + sum(moves[:i]).
        starts = (np.arange(moves.shape[0]) + 1) * self.hold_s + np.concatenate([[0.0], np.cumsum(moves)[:-1]])
        object.__setattr__(self, "_knots", starts)

    @property
    def duration_s(self) -> float:
        """Time at which the last point is reached and held [s] (plus one final hold)."""
        points = np.asarray(self.points)
        return float(points.shape[0] * self.hold_s + np.sum(self._moves))

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        points = np.asarray(self.points)
        position = np.broadcast_to(points[0], (*t.shape, 3)).copy()
        velocity, acceleration, jerk = (np.zeros((*t.shape, 3)) for _ in range(3))
        for i, (start, move) in enumerate(zip(self._knots, self._moves, strict=True)):
            s, s1, s2, s3 = smoothstep((t - start) / move)
            delta = points[i + 1] - points[i]
            reached = (t >= start)[..., None]
            moving = ((t >= start) & (t <= start + move))[..., None]
            position = np.where(reached, points[i] + s[..., None] * delta, position)
            velocity = np.where(moving, s1[..., None] * delta / move, velocity)
            acceleration = np.where(moving, s2[..., None] * delta / move**2, acceleration)
            jerk = np.where(moving, s3[..., None] * delta / move**3, jerk)
        return _sample(position, velocity, acceleration, jerk, self.yaw_rad)


def linear_chirp(t: np.ndarray, f0_hz: float, f1_hz: float, duration_s: float, taper_s: float) -> Derivatives:
    """w(t) sin(phi(t)) on [0, T] (0 outside) and its derivatives (see the module docstring)."""
    inside = (t >= 0.0) & (t <= duration_s)
    tc = np.clip(t, 0.0, duration_s)
    rate = (f1_hz - f0_hz) / duration_s
    phi = 2 * math.pi * (f0_hz * tc + 0.5 * rate * tc**2)
    p1 = 2 * math.pi * (f0_hz + rate * tc)
    p2 = 2 * math.pi * rate
    sin, cos = np.sin(phi), np.cos(phi)
    g = (sin, cos * p1, -sin * p1**2 + cos * p2, -cos * p1**3 - 3 * sin * p1 * p2)
    a0, a1, a2, a3 = smoothstep(tc / taper_s)
    b0, b1, b2, b3 = smoothstep((duration_s - tc) / taper_s)
    # w = a(t / T_taper) b((T - t) / T_taper); d/dt of b(.) flips the sign of odd derivatives.
    a = (a0, a1 / taper_s, a2 / taper_s**2, a3 / taper_s**3)
    b = (b0, -b1 / taper_s, b2 / taper_s**2, -b3 / taper_s**3)
    w = _product(a, b)
    out = _product(w, g)
    return tuple(np.where(inside, x, 0.0) for x in out)  # type: ignore[return-value]


def _product(f: Derivatives | tuple[np.ndarray, ...], g: Derivatives | tuple[np.ndarray, ...]) -> Derivatives:
    """Leibniz rule up to the third derivative."""
    return (
        f[0] * g[0],
        f[1] * g[0] + f[0] * g[1],
        f[2] * g[0] + 2 * f[1] * g[1] + f[0] * g[2],
        f[3] * g[0] + 3 * f[2] * g[1] + 3 * f[1] * g[2] + f[0] * g[3],
    )


@dataclass(frozen=True, eq=False)
class Chirp(Reference):
    """Sweep along `direction` about `centre`: amplitude [m], f0 -> f1 [Hz] over `duration_s`, tapered at both ends."""

    centre: ArrayLike = (0.0, 0.0, 1.0)
    direction: ArrayLike = (0.0, 0.0, 1.0)
    amplitude_m: float = 0.2
    f0_hz: float = 0.2
    f1_hz: float = 1.5
    duration_s: float = 15.0
    taper_s: float = 2.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        direction = np.asarray(self.direction, dtype=float)
        require(direction.shape == (3,) and float(np.linalg.norm(direction)) > 0, "direction must be a 3-vector")
        object.__setattr__(self, "direction", direction / np.linalg.norm(direction))
        object.__setattr__(self, "centre", np.asarray(self.centre, dtype=float))
        require(0 < self.f0_hz < self.f1_hz, "need 0 < f0_hz < f1_hz")
        require(0 < 2 * self.taper_s < self.duration_s, "need 0 < 2 taper_s < duration_s")
        require(self.amplitude_m > 0, "amplitude_m must be positive")

    @property
    def peak_acceleration_m_s2(self) -> float:
        """Upper bound of |a| ~ A (2 pi f1)^2 (the taper adds little) [m/s^2]."""
        return self.amplitude_m * (2 * math.pi * self.f1_hz) ** 2

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        values = linear_chirp(t, self.f0_hz, self.f1_hz, self.duration_s, self.taper_s)
        e = np.asarray(self.direction)
        p, v, a, j = (self.amplitude_m * x[..., None] * e for x in values)
        return _sample(np.asarray(self.centre) + p, v, a, j, self.yaw_rad)


@dataclass(frozen=True, eq=False)
class LapCircle(Reference):
    """`laps` whole laps of `circle` (its radius, centre, start angle, speed and direction), from rest to rest.

    The rate ramps over the circle's `ramp_time_s` up and again down; it ends where it started.
    """

    circle: Circle = field(default_factory=lambda: Circle(speed_m_s=1.0))
    laps: int = 2

    def __post_init__(self) -> None:
        require(self.laps >= 1, "laps must be >= 1")
        require(self.circle.ramp_time_s > 0, "the circle needs ramp_time_s > 0 to start and stop at rest")

    @property
    def duration_s(self) -> float:
        """T_end = 2 pi laps / Omega + T_ramp (each ramp loses Omega T_ramp / 2 of angle) [s]."""
        return 2 * math.pi * self.laps / abs(self.circle.rate_rad_s) + self.circle.ramp_time_s

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        rate, ramp, end = self.circle.rate_rad_s, self.circle.ramp_time_s, self.duration_s
        tc = np.clip(t, 0.0, end)
        late = tc > 0.5 * end
        mirrored = np.where(late, end - tc, tc)
        theta, w1, w2, w3 = smoothstep_phase(mirrored, rate, ramp, 0.0)
        total = 2 * math.pi * self.laps * math.copysign(1.0, rate)
        theta = np.where(late, total - theta, theta)
        w2 = np.where(late, -w2, w2)
        outside = (t < 0.0) | (t > end)
        w1, w2, w3 = (np.where(outside, 0.0, x) for x in (w1, w2, w3))
        f, f1, f2, f3 = self.circle.shape(theta)
        w1_, w2_, w3_ = w1[..., None], w2[..., None], w3[..., None]
        return _sample(f, f1 * w1_, f2 * w1_**2 + f1 * w2_, f3 * w1_**3 + 3.0 * f2 * w1_ * w2_ + f1 * w3_,
                       self.circle.yaw_rad)
