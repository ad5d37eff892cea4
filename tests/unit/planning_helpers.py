"""What the planner tests share: planning inputs for agents at rest (or at given velocities)."""

from __future__ import annotations

import numpy as np

from gcs.planning import PlanningInput

RADIUS_M = 0.1
"""Collision radius of every agent in these inputs [m]."""


def planning_inputs(t: float, position, goal, velocity=None) -> PlanningInput:
    """Every agent active, yaw 0, radius `RADIUS_M`; position and goal (N, 3) or (3,) [m], velocity zero if None."""
    position = np.atleast_2d(np.asarray(position, dtype=float))
    n = position.shape[0]
    return PlanningInput(
        time_s=t,
        position=position,
        velocity=np.zeros((n, 3)) if velocity is None else velocity,
        yaw=np.zeros(n),
        goal=np.atleast_2d(np.asarray(goal, dtype=float)),
        active=np.ones(n, dtype=bool),
        radius=np.full(n, RADIUS_M),
    )
