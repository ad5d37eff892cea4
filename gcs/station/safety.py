"""Goal validation, swarm formations and the swarm collision check against the virtual world.

Goals are validated against the geofence and the obstacles inflated by the agent's
collision radius (DESIGN §5: physical and virtual agents are checked against the same
virtual obstacles). The collision check flags every agent inside an obstacle's inflated
volume or another agent's safety radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.virtual_world.world import OBSTACLE_KINDS, World

MIN_GOAL_HEIGHT_M = 0.3
"""Lowest goal height above the ground [m]; lower is a landing, not a goal."""


def _fmt(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(v):.2f}" for v in point) + ")"


def goal_rejection(world: World, goal_m: np.ndarray, radius_m: float, ground_z_m: float = 0.0) -> str | None:
    """Why an agent of radius `radius_m` [m] cannot be sent to `goal_m` (3,) [m], or None if it can."""
    goal_m = np.asarray(goal_m, dtype=float)
    if goal_m.shape != (3,) or not np.all(np.isfinite(goal_m)):
        return f"goal must be three finite numbers [m], got {goal_m.tolist()}"
    fence = world.geofence.rejection_reason(goal_m, "goal")
    if fence is not None:
        return fence
    if goal_m[2] < ground_z_m + MIN_GOAL_HEIGHT_M:
        return f"goal {_fmt(goal_m)} is below the lowest goal height {ground_z_m + MIN_GOAL_HEIGHT_M:.2f} m (use Land)"
    if world.obstacle_count:
        nearest = world.nearest_obstacle(goal_m[None, :])
        distance = float(nearest.distance_m[0])
        kind = OBSTACLE_KINDS[int(nearest.kind[0])]
        index = int(nearest.index[0])
        if distance <= 0.0:
            return f"goal {_fmt(goal_m)} is inside an obstacle ({kind} {index})"
        if distance < radius_m:
            return (
                f"goal {_fmt(goal_m)} is {distance:.2f} m from an obstacle ({kind} {index}), "
                f"closer than the agent's collision radius {radius_m:.2f} m"
            )
    return None


def formation(center_m: np.ndarray, count: int, spacing_m: float) -> np.ndarray:
    """Goals (count, 3) [m] on a square grid of `spacing_m` centred at `center_m` (same height)."""
    columns = math.ceil(math.sqrt(count))
    rows = math.ceil(count / columns)
    index = np.arange(count)
    offsets = np.zeros((count, 3))
    offsets[:, 0] = (index % columns - (columns - 1) / 2.0) * spacing_m
    offsets[:, 1] = (index // columns - (rows - 1) / 2.0) * spacing_m
    return np.asarray(center_m, dtype=float) + offsets


@dataclass(frozen=True, slots=True)
class CollisionReport:
    """Collision state of N agents.

    Attributes:
        obstacle_clearance_m: distance from each agent's safety sphere to the nearest obstacle [m], (N,).
        agent_clearance_m: smallest gap between its safety sphere and another agent's [m], (N,).
        colliding: (N,) bool, either clearance below zero.
    """

    obstacle_clearance_m: np.ndarray
    agent_clearance_m: np.ndarray
    colliding: np.ndarray


def check_collisions(world: World, position_m: np.ndarray, radius_m: np.ndarray, active: np.ndarray) -> CollisionReport:
    """Swarm-to-obstacle and agent-to-agent check for agents at `position_m` (N, 3) [m].

    Args:
        world: the virtual world.
        position_m: agent positions (N, 3) [m; ENU].
        radius_m: collision radii (N,) [m].
        active: (N,) bool, agents that count (e.g. off the ground); others never collide.
    """
    n = position_m.shape[0]
    obstacle = world.distance(position_m) - radius_m if world.obstacle_count else np.full(n, np.inf)
    if n > 1:
        gaps = np.linalg.norm(position_m[:, None, :] - position_m[None, :, :], axis=-1)
        gaps -= radius_m[:, None] + radius_m[None, :]
        both = active[:, None] & active[None, :]
        gaps = np.where(both, gaps, np.inf)
        np.fill_diagonal(gaps, np.inf)
        agent = gaps.min(axis=1)
    else:
        agent = np.full(n, np.inf)
    colliding = active & ((obstacle < 0.0) | (agent < 0.0))
    return CollisionReport(obstacle_clearance_m=obstacle, agent_clearance_m=agent, colliding=colliding)
