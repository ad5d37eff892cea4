"""Identification manoeuvres (issue #8): excitation patterns for selected agents, inside a geofence box.

A `Manoeuvre` holds one reference per agent it flies (one, or two for the stacked pair), a
duration, and starts and ends every agent at rest at its hover point. `sample(t)` gives the
references of its agents as one `TrajectorySample` with arrays (N, ...), the form
`gcs.headless.fly` and the planner interface (`Planner.sample`) use. Construction refuses,
with the reason, a manoeuvre that leaves the geofence box or that does not start and end in a
hover. What each pattern excites (DESIGN §7):

- hover hold: noise floor, wind, battery sag;
- single-axis position steps: step response, latency, motor lag;
- thrust chirp (vertical): thrust scale, motor lag, latency on the z axis;
- attitude chirp (lateral): tilt dynamics, latency, rotor drag at low speed;
- circles at increasing speeds: rotor (linear) and quadratic drag, which grow with speed;
- near-ground passes: ground effect (Cheeseman-Bennett) at a few heights;
- stacked pair: downwash, an upper agent crossing over a hovering lower one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.references.base import Reference
from gcs.control.references.curves import Circle
from gcs.identification.excitation import Chirp, LapCircle, RestToRest
from gcs.types import TrajectorySample
from gcs.virtual_world.geofence import AxisAlignedBox

GEOFENCE_CHECK_RATE_HZ = 50.0
"""References are checked against the geofence at this rate [Hz]."""
HOVER_TOLERANCE_M = 1e-6
"""Start/end positions must match the hover point to this [m], with zero velocity."""
DEFAULT_HOLD_S = 2.0
DEFAULT_CIRCLE_SPEEDS_M_S = (0.5, 1.0, 1.5, 2.0)
DEFAULT_GROUND_HEIGHTS_M = (0.5, 0.3, 0.15)
DEFAULT_CHIRP_ACCELERATION_M_S2 = 2.0
"""Peak acceleration of the chirps [m/s^2]: clear excitation, far from thrust or tilt limits."""


@dataclass(frozen=True, eq=False)
class Manoeuvre:
    """One excitation pattern for `len(references)` agents; time 0 is its start.

    Attributes:
        name: e.g. "circle_1.5".
        references: one reference per agent, each sampled with times relative to the start.
        duration_s: length [s]; every agent is at rest at its hover point at 0 and at duration_s.
        kind: the pattern ("hover", "steps", "thrust_chirp", "attitude_chirp", "circle", "ground", "stacked").
    """

    name: str
    references: tuple[Reference, ...]
    duration_s: float
    kind: str

    @property
    def count(self) -> int:
        return len(self.references)

    @property
    def start_positions(self) -> np.ndarray:
        """Hover points at the start [m; ENU], (N, 3)."""
        return self.sample(0.0).position

    @property
    def end_positions(self) -> np.ndarray:
        return self.sample(self.duration_s).position

    def sample(self, t: float | ArrayLike) -> TrajectorySample:
        """References of the agents at time(s) t [s] since the start: arrays t.shape + (N, 3) and t.shape + (N,)."""
        samples = [r.sample(t) for r in self.references]
        axis = np.asarray(t).ndim
        return TrajectorySample(
            **{name: np.stack([getattr(s, name) for s in samples], axis=axis)
               for name in ("position", "velocity", "acceleration", "yaw", "yaw_rate", "jerk")}
        )

    def shifted(self, offsets: ArrayLike) -> Manoeuvre:
        """The same pattern flown by len(offsets) x N agents, copy k shifted by offsets[k] [m] (K, 3)."""
        from gcs.identification.campaign import Shifted

        shifts = np.atleast_2d(np.asarray(offsets, dtype=float))
        references = tuple(Shifted(r, shift) for shift in shifts for r in self.references)
        return Manoeuvre(self.name, references, self.duration_s, self.kind)

    def check(self, geofence: AxisAlignedBox) -> Manoeuvre:
        """Raise ValueError with the reason unless it stays inside `geofence` and starts and ends in a hover."""
        times = np.linspace(0.0, self.duration_s, max(2, math.ceil(self.duration_s * GEOFENCE_CHECK_RATE_HZ) + 1))
        positions = self.sample(times).position  # (T, N, 3)
        for agent in range(self.count):
            path = positions[:, agent]
            outside = ~geofence.contains(path)
            if np.any(outside):
                k = int(np.argmax(outside))
                point = ", ".join(f"{v:.2f}" for v in path[k])
                raise ValueError(
                    f"manoeuvre {self.name!r}: agent {agent} leaves the geofence at t = {times[k]:.2f} s, "
                    f"position ({point}) m; the box is {geofence.min_m.tolist()} .. {geofence.max_m.tolist()} m"
                )
        for label, t in (("start", 0.0), ("end", self.duration_s)):
            sample = self.sample(t)
            for agent in range(self.count):
                speed = float(np.linalg.norm(sample.velocity[agent]))
                acceleration = float(np.linalg.norm(sample.acceleration[agent]))
                if speed > HOVER_TOLERANCE_M or acceleration > HOVER_TOLERANCE_M:
                    raise ValueError(
                        f"manoeuvre {self.name!r}: agent {agent} is not hovering at its {label} "
                        f"(speed {speed:.3g} m/s, acceleration {acceleration:.3g} m/s^2)"
                    )
        return self


def _single(name: str, kind: str, reference: Reference, duration_s: float, geofence: AxisAlignedBox) -> Manoeuvre:
    return Manoeuvre(name, (reference,), duration_s, kind).check(geofence)


def hover_hold(hover: ArrayLike, geofence: AxisAlignedBox, *, duration_s: float = 8.0) -> Manoeuvre:
    """Hold the hover point [m; ENU] for `duration_s`."""
    point = np.asarray(hover, dtype=float)
    return _single("hover", "hover", RestToRest(points=point[None], hold_s=duration_s), duration_s, geofence)


def position_steps(
    hover: ArrayLike, geofence: AxisAlignedBox, *, axis: int = 0, amplitude_m: float = 0.6,
    move_s: float = 1.0, hold_s: float = DEFAULT_HOLD_S,
) -> Manoeuvre:
    """Steps along one world axis (0 x, 1 y, 2 z): +a, back, -a, back, each a fast rest-to-rest move."""
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0 (x), 1 (y) or 2 (z), got {axis}")
    point = np.asarray(hover, dtype=float)
    e = np.eye(3)[axis] * amplitude_m
    reference = RestToRest(points=np.stack([point, point + e, point, point - e, point]), move_s=move_s, hold_s=hold_s)
    return _single(f"steps_{'xyz'[axis]}", "steps", reference, reference.duration_s, geofence)


def _chirp(
    name: str, kind: str, hover: ArrayLike, direction: Sequence[float], geofence: AxisAlignedBox, *,
    amplitude_m: float, f0_hz: float, f1_hz: float, duration_s: float, max_acceleration_m_s2: float,
) -> Manoeuvre:
    amplitude = min(amplitude_m, max_acceleration_m_s2 / (2 * math.pi * f1_hz) ** 2)
    reference = Chirp(centre=hover, direction=direction, amplitude_m=amplitude, f0_hz=f0_hz, f1_hz=f1_hz,
                      duration_s=duration_s, taper_s=min(2.0, duration_s / 4))
    return _single(name, kind, reference, duration_s, geofence)


def thrust_chirp(
    hover: ArrayLike, geofence: AxisAlignedBox, *, amplitude_m: float = 0.25, f0_hz: float = 0.2,
    f1_hz: float = 1.2, duration_s: float = 16.0, max_acceleration_m_s2: float = DEFAULT_CHIRP_ACCELERATION_M_S2,
) -> Manoeuvre:
    """Vertical chirp: the collective thrust sweeps in frequency (amplitude capped by `max_acceleration_m_s2`)."""
    return _chirp("thrust_chirp", "thrust_chirp", hover, (0.0, 0.0, 1.0), geofence, amplitude_m=amplitude_m,
                  f0_hz=f0_hz, f1_hz=f1_hz, duration_s=duration_s, max_acceleration_m_s2=max_acceleration_m_s2)


def attitude_chirp(
    hover: ArrayLike, geofence: AxisAlignedBox, *, axis: int = 0, amplitude_m: float = 0.4, f0_hz: float = 0.2,
    f1_hz: float = 1.2, duration_s: float = 16.0, max_acceleration_m_s2: float = DEFAULT_CHIRP_ACCELERATION_M_S2,
) -> Manoeuvre:
    """Lateral chirp along x (axis 0) or y (1): tilt (roll or pitch) sweeps in frequency."""
    if axis not in (0, 1):
        raise ValueError(f"attitude chirp axis must be 0 (x) or 1 (y), got {axis}")
    return _chirp(f"attitude_chirp_{'xy'[axis]}", "attitude_chirp", hover, tuple(np.eye(3)[axis]), geofence,
                  amplitude_m=amplitude_m, f0_hz=f0_hz, f1_hz=f1_hz, duration_s=duration_s,
                  max_acceleration_m_s2=max_acceleration_m_s2)


def circle(
    hover: ArrayLike, geofence: AxisAlignedBox, *, speed_m_s: float, radius_m: float = 1.0, laps: int = 2,
    ramp_time_s: float = 2.5,
) -> Manoeuvre:
    """`laps` laps of a horizontal circle through the hover point (centre at hover - r e_x), rest to rest."""
    point = np.asarray(hover, dtype=float)
    shape = Circle(radius_m=radius_m, centre=point - np.array([radius_m, 0.0, 0.0]), speed_m_s=speed_m_s,
                   ramp_time_s=ramp_time_s)
    reference = LapCircle(circle=shape, laps=laps)
    return _single(f"circle_{speed_m_s:g}", "circle", reference, reference.duration_s, geofence)


def circles(hover: ArrayLike, geofence: AxisAlignedBox, *, speeds_m_s: Sequence[float] = DEFAULT_CIRCLE_SPEEDS_M_S,
            radius_m: float = 1.0, laps: int = 2) -> list[Manoeuvre]:
    """Circles at increasing speeds (at least three)."""
    if len(speeds_m_s) < 3 or list(speeds_m_s) != sorted(speeds_m_s):
        raise ValueError(f"need at least three increasing circle speeds, got {list(speeds_m_s)}")
    return [circle(hover, geofence, speed_m_s=v, radius_m=radius_m, laps=laps) for v in speeds_m_s]


def ground_passes(
    hover: ArrayLike, geofence: AxisAlignedBox, *, heights_m: Sequence[float] = DEFAULT_GROUND_HEIGHTS_M,
    length_m: float = 1.5, pass_s: float = 3.0, hold_s: float = DEFAULT_HOLD_S,
) -> Manoeuvre:
    """Horizontal passes along x at each height [m above the box floor], alternating direction, then back up."""
    point = np.asarray(hover, dtype=float)
    floor = float(geofence.min_m[2])
    points = [point]
    x_far = point[0] + length_m
    for k, height in enumerate(heights_m):
        x_from, x_to = (point[0], x_far) if k % 2 == 0 else (x_far, point[0])
        points += [np.array([x_from, point[1], floor + height]), np.array([x_to, point[1], floor + height])]
    points.append(np.array([point[0], point[1], points[-1][2]]))
    points.append(point)
    descent = max(1.5, abs(point[2] - floor - heights_m[0]) / 0.5)
    moves = [descent] + [pass_s if i % 2 == 0 else 1.5 for i in range(2 * len(heights_m) - 1)] + [pass_s, descent]
    reference = RestToRest(points=np.stack(points), move_s=np.asarray(moves[: len(points) - 1]), hold_s=hold_s)
    return _single("ground", "ground", reference, reference.duration_s, geofence)


def stacked_pair(
    lower_hover: ArrayLike, geofence: AxisAlignedBox, *, separation_m: float = 0.6, cross_m: float = 1.2,
    cross_s: float = 4.0, crossings: int = 4, hold_s: float = DEFAULT_HOLD_S,
) -> Manoeuvre:
    """Downwash: agent 0 hovers at `lower_hover`; agent 1, `separation_m` above, crosses over it `crossings` times.

    Agent 1's hover point is `cross_m` / 2 to the -x side of the point above agent 0.
    """
    lower = np.asarray(lower_hover, dtype=float)
    above = lower + np.array([0.0, 0.0, separation_m])
    side = np.array([cross_m / 2, 0.0, 0.0])
    ends = [above - side if k % 2 == 0 else above + side for k in range(crossings + 1)]
    if crossings % 2 == 1:
        ends.append(above - side)
    upper = RestToRest(points=np.stack(ends), move_s=cross_s, hold_s=hold_s)
    duration = upper.duration_s
    lower_reference = RestToRest(points=lower[None], hold_s=duration)
    return Manoeuvre("stacked", (lower_reference, upper), duration, "stacked").check(geofence)


def standard_library(hover: ArrayLike, geofence: AxisAlignedBox) -> list[Manoeuvre]:
    """Every single-agent pattern from one hover point, in flight order (the stacked pair needs two agents)."""
    return [
        hover_hold(hover, geofence),
        position_steps(hover, geofence, axis=0),
        position_steps(hover, geofence, axis=1),
        position_steps(hover, geofence, axis=2, amplitude_m=0.3),
        thrust_chirp(hover, geofence),
        attitude_chirp(hover, geofence, axis=0),
        attitude_chirp(hover, geofence, axis=1),
        *circles(hover, geofence),
        ground_passes(hover, geofence),
    ]
