"""Analytic references: hover, step, and curves flown along a phase angle (circle, helix, lemniscate).

A curve is a shape P = f(theta) and a phase theta(t). By the chain rule

    V = f' theta',  A = f'' theta'^2 + f' theta'',
    J = f''' theta'^3 + 3 f'' theta' theta'' + f' theta''',

so every curve gives exact velocity, acceleration and jerk. The phase starts from rest:
its rate rises from 0 to the cruise rate Omega over `ramp_time_s` along the quintic
smoothstep s(u) = 10u^3 - 15u^4 + 6u^5, whose first two derivatives vanish at both ends,
so acceleration and jerk are continuous (no kick at the start or at cruise). With
`ramp_time_s = 0` the curve is flown at cruise rate for all t (start the vehicle on the
curve at speed).
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.references.base import Reference, constant_sample, require, vector3
from gcs.types import TrajectorySample

YawMode = Literal["fixed", "tangent", "centre"]
DEFAULT_RAMP_TIME_S = 3.0
"""Default time to reach cruise angular rate from rest [s]."""
DEFAULT_CENTRE_M = (0.0, 0.0, 1.0)
_EPS = 1e-12


@dataclass(frozen=True, eq=False)
class Hover(Reference):
    """Hold `position` [m; ENU] (3,) with heading `yaw_rad`."""

    position: ArrayLike = DEFAULT_CENTRE_M
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", vector3(self.position, "position"))

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        return constant_sample(np.asarray(self.position), self.yaw_rad, t)


@dataclass(frozen=True, eq=False)
class Step(Reference):
    """Hold `initial_position`, then jump to `final_position` at `step_time_s` (derivatives zero)."""

    initial_position: ArrayLike = DEFAULT_CENTRE_M
    final_position: ArrayLike = (1.0, 0.0, 1.0)
    step_time_s: float = 1.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "initial_position", vector3(self.initial_position, "initial_position"))
        object.__setattr__(self, "final_position", vector3(self.final_position, "final_position"))
        require(math.isfinite(self.step_time_s), "step_time_s must be finite")

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        after = (t >= self.step_time_s)[..., None]
        position = np.where(after, np.asarray(self.final_position), np.asarray(self.initial_position))
        return constant_sample(position, self.yaw_rad, t)


def smoothstep_phase(
    t: np.ndarray, rate_rad_s: float, ramp_time_s: float, start_time_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """theta and its first three time derivatives for a rate ramped by the quintic smoothstep.

    theta' = Omega s(u), u = (t - t0) / T in [0, 1]; theta = Omega T S(u) with
    S(u) = 5u^4/2 - 3u^5 + u^6 (so theta = Omega (t - t0 - T/2) at cruise).
    Before t0 the phase is 0 and at rest; with T = 0 it is Omega (t - t0) for all t.
    """
    tau = t - start_time_s
    if ramp_time_s <= 0.0:
        return rate_rad_s * tau, np.full_like(tau, rate_rad_s), np.zeros_like(tau), np.zeros_like(tau)
    u = np.clip(tau / ramp_time_s, 0.0, 1.0)
    ramp_theta = rate_rad_s * ramp_time_s * (2.5 * u**4 - 3.0 * u**5 + u**6)
    theta = np.where(tau > ramp_time_s, rate_rad_s * (tau - 0.5 * ramp_time_s), ramp_theta)
    theta_1 = rate_rad_s * (10.0 * u**3 - 15.0 * u**4 + 6.0 * u**5)
    theta_2 = rate_rad_s * 30.0 * u**2 * (1.0 - u) ** 2 / ramp_time_s
    theta_3 = rate_rad_s * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / ramp_time_s**2
    return theta, theta_1, theta_2, theta_3


@dataclass(frozen=True, eq=False)
class PhaseCurve(Reference):
    """A shape f(theta) flown with a smoothstep-ramped phase (see the module docstring).

    Subclasses give `rate_rad_s` (signed cruise rate), `ramp_time_s`, `start_time_s`,
    `yaw_mode`, `yaw_rad` and `shape`.
    """

    @property
    @abstractmethod
    def rate_rad_s(self) -> float:
        """Cruise angular rate of the phase [rad/s]; negative flies the curve backwards."""

    ramp_time_s: float = DEFAULT_RAMP_TIME_S
    start_time_s: float = 0.0
    yaw_mode: YawMode = "fixed"
    yaw_rad: float = 0.0
    """Heading for yaw_mode 'fixed'; an offset added to the heading of the other modes [rad]."""

    @abstractmethod
    def shape(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """f(theta) [m; ENU] and its derivatives d^k f / d theta^k, k = 1..3, each theta.shape + (3,)."""

    def _check_common(self) -> None:
        require(self.ramp_time_s >= 0.0 and math.isfinite(self.ramp_time_s), "ramp_time_s must be >= 0")
        require(math.isfinite(self.start_time_s), "start_time_s must be finite")
        require(self.yaw_mode in ("fixed", "tangent", "centre"), f"unknown yaw_mode {self.yaw_mode!r}")

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        theta, w1, w2, w3 = smoothstep_phase(t, self.rate_rad_s, self.ramp_time_s, self.start_time_s)
        f, f1, f2, f3 = self.shape(theta)
        w1_, w2_, w3_ = w1[..., None], w2[..., None], w3[..., None]
        velocity = f1 * w1_
        acceleration = f2 * w1_**2 + f1 * w2_
        jerk = f3 * w1_**3 + 3.0 * f2 * w1_ * w2_ + f1 * w3_
        yaw, yaw_rate = self._yaw(f, f1, f2, velocity, w1)
        return TrajectorySample(
            position=f, velocity=velocity, acceleration=acceleration, yaw=yaw, yaw_rate=yaw_rate, jerk=jerk
        )

    def _yaw(
        self, f: np.ndarray, f1: np.ndarray, f2: np.ndarray, velocity: np.ndarray, theta_rate: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.yaw_mode == "fixed":
            return np.full(theta_rate.shape, float(self.yaw_rad)), np.zeros(theta_rate.shape)
        if self.yaw_mode == "tangent":
            # Heading of the direction of travel, sign(Omega) f'; defined at rest too.
            direction = math.copysign(1.0, self.rate_rad_s)
            hx, hy = direction * f1[..., 0], direction * f1[..., 1]
            cross = f1[..., 0] * f2[..., 1] - f1[..., 1] * f2[..., 0]
            yaw_rate = cross / np.maximum(hx**2 + hy**2, _EPS) * theta_rate
            return np.arctan2(hy, hx) + self.yaw_rad, yaw_rate
        # "centre": face the curve's centre; d/dt atan2(d) with d = c - P, d' = -V.
        d = self.centre_m[:2] - f[..., :2]
        yaw_rate = (-d[..., 0] * velocity[..., 1] + d[..., 1] * velocity[..., 0]) / np.maximum(
            np.sum(d**2, axis=-1), _EPS
        )
        return np.arctan2(d[..., 1], d[..., 0]) + self.yaw_rad, yaw_rate

    @property
    def centre_m(self) -> np.ndarray:
        """Centre of the curve [m; ENU] (3,)."""
        raise ValueError(f"{type(self).__name__} has no centre to face")  # pragma: no cover - overridden


def _cruise_rate(
    radius_m: float, speed_m_s: float | None, max_acceleration_m_s2: float | None, angular_rate_rad_s: float | None
) -> float:
    """|Omega| from exactly one of v = r Omega, a = r Omega^2 (centripetal) or Omega itself."""
    given = [x for x in (speed_m_s, max_acceleration_m_s2, angular_rate_rad_s) if x is not None]
    require(len(given) == 1, "give exactly one of speed_m_s, max_acceleration_m_s2, angular_rate_rad_s")
    require(all(x > 0.0 and math.isfinite(x) for x in given), "the speed must be a positive number")
    if speed_m_s is not None:
        return speed_m_s / radius_m
    if max_acceleration_m_s2 is not None:
        return math.sqrt(max_acceleration_m_s2 / radius_m)
    assert angular_rate_rad_s is not None
    return angular_rate_rad_s


@dataclass(frozen=True, eq=False)
class Circle(PhaseCurve):
    """Horizontal circle around `centre` (its z is the height), counter-clockwise seen from above.

    The cruise speed is set by exactly one of `speed_m_s` (v = r Omega),
    `max_acceleration_m_s2` (the cruise centripetal acceleration r Omega^2) or
    `angular_rate_rad_s`: r = 1.5 m with 13.5 m/s^2 is 4.5 m/s at 3 rad/s (Gestelt).
    Starts at centre + r (cos a0, sin a0, 0), a0 = `start_angle_rad`.
    """

    radius_m: float = 1.0
    centre: ArrayLike = DEFAULT_CENTRE_M
    speed_m_s: float | None = None
    max_acceleration_m_s2: float | None = None
    angular_rate_rad_s: float | None = None
    start_angle_rad: float = 0.0
    clockwise: bool = False
    _rate: float = field(init=False, repr=False, default=0.0)

    def __post_init__(self) -> None:
        require(self.radius_m > 0.0 and math.isfinite(self.radius_m), "radius_m must be positive")
        object.__setattr__(self, "centre", vector3(self.centre, "centre"))
        rate = _cruise_rate(self.radius_m, self.speed_m_s, self.max_acceleration_m_s2, self.angular_rate_rad_s)
        object.__setattr__(self, "_rate", -rate if self.clockwise else rate)
        self._check_common()

    @property
    def rate_rad_s(self) -> float:
        return self._rate

    @property
    def centre_m(self) -> np.ndarray:
        return np.asarray(self.centre)

    @property
    def speed(self) -> float:
        """Cruise speed [m/s]."""
        return abs(self._rate) * self.radius_m

    @property
    def period_s(self) -> float:
        """Time of one lap at cruise [s]."""
        return 2.0 * math.pi / abs(self._rate)

    def shape(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        angle = theta + self.start_angle_rad
        c, s, z = np.cos(angle), np.sin(angle), np.zeros_like(angle)
        r = self.radius_m
        centre = np.asarray(self.centre)
        return (
            centre + r * np.stack([c, s, z], axis=-1),
            r * np.stack([-s, c, z], axis=-1),
            r * np.stack([-c, -s, z], axis=-1),
            r * np.stack([s, -c, z], axis=-1),
        )


@dataclass(frozen=True, eq=False)
class Helix(Circle):
    """A `Circle` that climbs at `climb_rate_m_s` [m/s] once at cruise rate (z = c_z + climb theta / Omega)."""

    climb_rate_m_s: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        require(math.isfinite(self.climb_rate_m_s), "climb_rate_m_s must be finite")

    def shape(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        f, f1, f2, f3 = super().shape(theta)
        climb_per_rad = self.climb_rate_m_s / self.rate_rad_s
        f = f.copy()
        f[..., 2] += climb_per_rad * theta
        f1 = f1.copy()
        f1[..., 2] = climb_per_rad
        return f, f1, f2, f3


@dataclass(frozen=True, eq=False)
class Lemniscate(PhaseCurve):
    """Figure-eight of Gerono: P = c + (A sin theta, B sin 2 theta, 0), one loop per `period_s`.

    Starts at the centre crossing, heading +x. `yaw_mode` 'centre' is refused (the
    curve passes through its centre).
    """

    amplitude_x_m: float = 1.5
    amplitude_y_m: float = 0.75
    period_s: float = 8.0
    centre: ArrayLike = DEFAULT_CENTRE_M

    def __post_init__(self) -> None:
        require(self.amplitude_x_m > 0.0 and self.amplitude_y_m > 0.0, "amplitudes must be positive")
        require(self.period_s > 0.0 and math.isfinite(self.period_s), "period_s must be positive")
        object.__setattr__(self, "centre", vector3(self.centre, "centre"))
        self._check_common()
        require(self.yaw_mode != "centre", "a lemniscate passes through its centre; use yaw_mode fixed or tangent")

    @property
    def rate_rad_s(self) -> float:
        return 2.0 * math.pi / self.period_s

    def shape(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        a, b = self.amplitude_x_m, self.amplitude_y_m
        s1, c1, s2, c2 = np.sin(theta), np.cos(theta), np.sin(2 * theta), np.cos(2 * theta)
        z = np.zeros_like(theta)
        return (
            np.asarray(self.centre) + np.stack([a * s1, b * s2, z], axis=-1),
            np.stack([a * c1, 2 * b * c2, z], axis=-1),
            np.stack([-a * s1, -4 * b * s2, z], axis=-1),
            np.stack([-a * c1, -8 * b * c2, z], axis=-1),
        )
