"""Back-end of the pipeline: a minimum-jerk trajectory kept inside the corridor and the limits.

Iterative refinement in the manner of Richter, Bry and Roy (2016, "Polynomial trajectory
planning for aggressive quadrotor flight", §3-4): allocate segment times from the speed
and acceleration limits (a trapezoid profile per straight piece, stretched by
`time_factor`), solve the minimum-jerk polynomial through the corridor waypoints, sample
it, then

- where a sample leaves the corridor (or comes closer than the agent radius to an
  obstacle), split that segment at its midpoint: the midpoint lies on the straight piece,
  inside its box, and pulls the curve back towards the piece;
- where speed or acceleration exceed the limits, stretch all durations by
  max(v / v_max, sqrt(a / a_max)) (time scaling by k divides speeds by k and accelerations
  by k^2);

until the samples pass or `max_iterations` is used up (then no trajectory: the caller
stops the agent and retries).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gcs.planning.corridor import Corridor
from gcs.planning.grid import PlanningGrid
from gcs.planning.trajectory import (
    Polynomial,
    evaluate_fast,
    minimum_jerk_fast,
    minimum_jerk_from_state,
    trapezoid_durations,
)


class ObstacleDistance(Protocol):
    """What the back-end checks samples against: the world, or what an agent has sensed of it."""

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] (or a lower bound of it) from points (M, 3) [m; ENU] to the obstacles -> (M,)."""
        ...


_LIMIT_SLACK = 1.02
"""Tolerated overshoot of the speed and acceleration limits before re-timing [-]."""
_STRETCH_MARGIN = 1.05
"""Extra stretch on top of the ratio that the limit violation asks for [-]."""
_MIN_DURATION_S = 0.05
"""Shortest segment duration [s] (keeps the linear system well conditioned)."""
_HALF_CELL_DIAGONAL = 0.5 * math.sqrt(3.0)
"""Farthest a point is from its nearest cell centre [cells]."""
_BOUND_SLACK_M = 1e-9
"""Rounding allowance of the clearance lower bound [m]."""


@dataclass(frozen=True, slots=True)
class BackendLimits:
    """Limits and tolerances of the back-end.

    Attributes:
        max_speed_m_s: |v| limit [m/s].
        max_acceleration_m_s2: |a| limit [m/s^2].
        time_factor: stretch of the trapezoid time allocation [-] (>= 1).
        check_dt_s: sampling step of the checks [s].
        max_iterations: refinement rounds before giving up.
        min_clearance_m: smallest exact distance from a sample to an obstacle [m] (the agent radius).
    """

    max_speed_m_s: float
    max_acceleration_m_s2: float
    time_factor: float = 1.3
    check_dt_s: float = 0.05
    max_iterations: int = 10
    min_clearance_m: float = 0.0


def _segment_of(knots: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.clip(np.searchsorted(knots, t, side="right") - 1, 0, knots.shape[0] - 2)


def clear_of_obstacles(
    points: np.ndarray, min_clearance_m: float, world: ObstacleDistance, grid: PlanningGrid | None
) -> np.ndarray:
    """Points (S, 3) [m] at least `min_clearance_m` [m] from every obstacle (exact) -> bool (S,).

    With a grid, the exact distance is computed only where the grid cannot vouch for the
    point: the signed distance is 1-Lipschitz, so it is at least the clearance of the
    nearest cell centre minus half a cell diagonal. The answer is the same as without.
    """
    if grid is None:
        return world.distance(points) >= min_clearance_m
    index = np.rint((points - grid.origin_m) / grid.resolution_m).astype(np.int64)
    inside = np.all((index >= 0) & (index < np.array(grid.shape)), axis=1)
    bound = np.full(points.shape[0], -np.inf)
    cells = index[inside]
    bound[inside] = grid.clearance_m[cells[:, 0], cells[:, 1], cells[:, 2]]
    clear = bound - _HALF_CELL_DIAGONAL * grid.resolution_m - _BOUND_SLACK_M >= min_clearance_m
    if not np.all(clear):
        unsure = ~clear
        clear[unsure] = world.distance(points[unsure]) >= min_clearance_m
    return clear


def _sample_checks(
    points: np.ndarray,
    box_of_sample: np.ndarray,
    corridor: Corridor,
    min_clearance_m: float,
    world: ObstacleDistance,
    grid: PlanningGrid | None,
    skip_corridor: np.ndarray,
) -> np.ndarray:
    """Samples (S, 3) [m] inside the corridor (own box, else any box; or skipped) and clear of obstacles -> (S,)."""
    if grid is None:
        boxes = corridor.boxes_m[box_of_sample]
        inside = np.all((points >= boxes[:, 0] - 1e-9) & (points <= boxes[:, 1] + 1e-9), axis=1)
        outside = ~inside
        if np.any(outside):  # a sample may also lie in a neighbouring piece's box
            inside[outside] = corridor.contains(points[outside])
        return (inside | skip_corridor) & clear_of_obstacles(points, min_clearance_m, world, None)
    from gcs.planning.trajectory_compiled import corridor_samples_kernel  # the same checks, compiled

    in_corridor, surely_clear = corridor_samples_kernel(
        np.ascontiguousarray(points), np.ascontiguousarray(box_of_sample, dtype=np.int64), corridor.boxes_m,
        grid.clearance_m, np.asarray(grid.origin_m, dtype=float), float(grid.resolution_m),
        _HALF_CELL_DIAGONAL * grid.resolution_m, _BOUND_SLACK_M, float(min_clearance_m),
    )  # fmt: skip
    inside = in_corridor | skip_corridor
    unsure = inside & ~surely_clear  # the exact distance only where it can change the answer
    if np.any(unsure):
        inside[unsure] = world.distance(points[unsure]) >= min_clearance_m
    return inside


def fit_in_corridor(
    corridor: Corridor,
    start_velocity: np.ndarray,
    start_acceleration: np.ndarray,
    start_time_s: float,
    limits: BackendLimits,
    world: ObstacleDistance,
    *,
    skip_corridor_until_s: float = 0.0,
    skip_corridor_last_s: float = 0.0,
    grid: PlanningGrid | None = None,
) -> Polynomial | None:
    """A trajectory from corridor.waypoints_m[0] (moving) to the last waypoint (at rest), or None.

    Args:
        corridor: waypoints (M + 1, 3) and boxes (M, 2, 3) [m].
        start_velocity: [m/s] (3,). start_acceleration: [m/s^2] (3,).
        start_time_s: absolute time of the first waypoint [s].
        limits: see `BackendLimits`.
        world: for the exact clearance check of the samples (the World, or an agent's sensed obstacles).
        skip_corridor_until_s: time after the start [s] during which samples may lie outside
            the corridor (the agent starts inside an inflated zone and leaves it).
        skip_corridor_last_s: the same for the final seconds (a goal inside the inflated zone but
            clear of the obstacle by the agent radius). The exact clearance check always applies.
        grid: the planning grid, to skip exact distances where its clearance field suffices (same result).
    """
    waypoints = corridor.waypoints_m.copy()
    box_of_segment = np.arange(waypoints.shape[0] - 1)
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    durations = np.maximum(
        limits.time_factor * trapezoid_durations(lengths, limits.max_speed_m_s, limits.max_acceleration_m_s2),
        _MIN_DURATION_S,
    )
    for _ in range(limits.max_iterations):
        coefficients = minimum_jerk_fast(waypoints, durations, start_velocity, start_acceleration)
        knots = start_time_s + np.concatenate([[0.0], np.cumsum(durations)])
        t = np.arange(start_time_s, knots[-1], limits.check_dt_s)
        t = np.append(t, knots[-1])
        p, v, a = (x[:, 0] for x in evaluate_fast(coefficients[None], knots[None], t, derivatives=3))
        segment = _segment_of(knots, t)
        skipped = (t - start_time_s < skip_corridor_until_s) | (knots[-1] - t < skip_corridor_last_s)
        inside = _sample_checks(p, box_of_segment[segment], corridor, limits.min_clearance_m, world, grid, skipped)
        if not np.all(inside):
            bad = np.unique(segment[~inside])
            midpoints = 0.5 * (waypoints[bad] + waypoints[bad + 1])
            waypoints = np.insert(waypoints, bad + 1, midpoints, axis=0)
            box_of_segment = np.insert(box_of_segment, bad + 1, box_of_segment[bad])
            durations = np.insert(durations, bad + 1, 0.5 * durations[bad])
            durations[bad + np.arange(bad.size)] *= 0.5
            durations = np.maximum(durations, _MIN_DURATION_S)
            continue
        speed_ratio = float(np.max(np.linalg.norm(v, axis=1))) / limits.max_speed_m_s
        accel_ratio = float(np.max(np.linalg.norm(a, axis=1))) / limits.max_acceleration_m_s2
        if speed_ratio > _LIMIT_SLACK or accel_ratio > _LIMIT_SLACK:
            durations *= _STRETCH_MARGIN * max(speed_ratio, np.sqrt(accel_ratio), 1.0)
            continue
        return Polynomial(coefficients, knots)
    return None


def braking(
    position: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    start_time_s: float,
    max_acceleration_m_s2: float,
) -> Polynomial:
    """Come to rest from a moving state along the current direction of travel (one quintic segment).

    The stop point is p + v T / 2 with T = 2 |v| / a_max (+ a short floor), the distance a
    constant deceleration would need; used when no valid plan exists so the agent holds.
    """
    speed = float(np.linalg.norm(velocity))
    duration = max(2.0 * speed / max_acceleration_m_s2, 0.3)
    end = position + 0.5 * duration * velocity
    waypoints = np.stack([position, end])
    coefficients = minimum_jerk_from_state(waypoints, np.array([duration]), velocity, acceleration)
    return Polynomial(coefficients, np.array([start_time_s, start_time_s + duration]))
