"""Where an agent may be sent: the one goal check of the station and the planners.

A goal is valid when it is three finite numbers, inside the geofence, not below the lowest
goal height the caller sets (the station: a goal near the ground is a landing), and at
least the agent's collision radius from every obstacle (DESIGN §5: physical and virtual
agents are checked against the same virtual obstacles).
"""

from __future__ import annotations

import numpy as np

from gcs.virtual_world.world import OBSTACLE_KINDS, World


def _format(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(v):.2f}" for v in point) + ")"


def goal_rejection(
    world: World, goal_m: np.ndarray, radius_m: float, *, lowest_z_m: float | None = None
) -> str | None:
    """Why an agent of radius `radius_m` [m] cannot be sent to `goal_m` (3,) [m; ENU], or None if it can.

    Args:
        world: the virtual world (geofence and obstacles).
        goal_m: the goal [m; ENU], shape (3,).
        radius_m: the agent's collision radius [m].
        lowest_z_m: the lowest goal height [m; world z]; None: no limit below the geofence's.
    """
    goal_m = np.asarray(goal_m, dtype=float)
    if goal_m.shape != (3,) or not np.all(np.isfinite(goal_m)):
        return f"goal must be three finite numbers [m], got {goal_m.tolist()}"
    fence = world.geofence.rejection_reason(goal_m, "goal")
    if fence is not None:
        return fence
    if lowest_z_m is not None and goal_m[2] < lowest_z_m:
        return f"goal {_format(goal_m)} is below the lowest goal height {lowest_z_m:.2f} m (use Land)"
    if world.obstacle_count == 0:
        return None
    nearest = world.nearest_obstacle(goal_m[None, :])
    distance = float(nearest.distance_m[0])
    obstacle = f"{OBSTACLE_KINDS[int(nearest.kind[0])]} {int(nearest.index[0])}"
    if distance <= 0.0:
        return f"goal {_format(goal_m)} is inside an obstacle ({obstacle}, {-distance:.2f} m deep)"
    if distance < radius_m:
        return (
            f"goal {_format(goal_m)} is {distance:.2f} m from an obstacle ({obstacle}), "
            f"closer than the agent's collision radius {radius_m:.2f} m"
        )
    return None
