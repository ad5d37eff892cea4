"""Goal validation shared by the planners: REJECTED goals and their reasons (issue #3, bad input)."""

from __future__ import annotations

import numpy as np

from gcs.virtual_world.world import World


def _format(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in point) + ")"


def check_goal(world: World, goal_m: np.ndarray, radius_m: float) -> str | None:
    """Why a goal (3,) [m; ENU] is invalid for an agent of radius `radius_m` [m], or None if it is valid.

    A goal is invalid when it is not finite, outside the geofence, or closer than the agent
    radius to an obstacle (inside it, or the agent would touch it there).
    """
    goal_m = np.asarray(goal_m, dtype=float)
    if goal_m.shape != (3,) or not np.all(np.isfinite(goal_m)):
        return f"goal {goal_m.tolist()} is not a finite (x, y, z) point"
    reason = world.geofence.rejection_reason(goal_m, label="goal")
    if reason is not None:
        return reason
    clearance = float(world.distance(goal_m[None])[0])
    if clearance < 0.0:
        return f"goal {_format(goal_m)} is inside an obstacle ({-clearance:.2f} m deep)"
    if clearance < radius_m:
        return (
            f"goal {_format(goal_m)} is {clearance:.2f} m from an obstacle, "
            f"closer than the agent radius {radius_m:.2f} m"
        )
    return None
