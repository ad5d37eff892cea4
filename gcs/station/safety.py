"""The station's safety rules on top of the world's checks: the lowest goal height, swarm formations.

Goals are checked by the world's one goal check (`gcs.virtual_world.goals`), with the station's
lowest goal height above the ground; the swarm collision check at every control tick is the
world's too (`gcs.virtual_world.collision.check_swarm_collisions`, airborne agents active).
"""

from __future__ import annotations

import math

import numpy as np

from gcs.virtual_world.goals import goal_rejection as world_goal_rejection
from gcs.virtual_world.world import World

MIN_GOAL_HEIGHT_M = 0.3
"""Lowest goal height above the ground [m]; lower is a landing, not a goal."""


def goal_rejection(world: World, goal_m: np.ndarray, radius_m: float, ground_z_m: float = 0.0) -> str | None:
    """Why an agent of radius `radius_m` [m] cannot be sent to `goal_m` (3,) [m], or None if it can.

    The world's goal check with the lowest goal height MIN_GOAL_HEIGHT_M above the ground at `ground_z_m` [m].
    """
    return world_goal_rejection(world, goal_m, radius_m, lowest_z_m=ground_z_m + MIN_GOAL_HEIGHT_M)


def formation(center_m: np.ndarray, count: int, spacing_m: float) -> np.ndarray:
    """Goals (count, 3) [m] on a square grid of `spacing_m` centred at `center_m` (same height)."""
    columns = math.ceil(math.sqrt(count))
    rows = math.ceil(count / columns)
    index = np.arange(count)
    offsets = np.zeros((count, 3))
    offsets[:, 0] = (index % columns - (columns - 1) / 2.0) * spacing_m
    offsets[:, 1] = (index // columns - (rows - 1) / 2.0) * spacing_m
    return np.asarray(center_m, dtype=float) + offsets
