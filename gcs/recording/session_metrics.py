"""Per-agent metrics of a flown session (recorded or re-run), the same as `gcs scenario` reports.

Pure: positions (T, N, 3) at times (T,), each agent's goal and the time it was given, the
collision radii and the world. Metric names match `gcs.headless.scenario_report`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.virtual_world.collision import track_collisions
from gcs.virtual_world.world import World

METRIC_NAMES = (
    "reached_goal", "time_to_goal_s", "path_length_m", "min_obstacle_clearance_m", "min_inter_agent_distance_m",
    "collisions",
)


@dataclass(frozen=True)
class FlownTrack:
    """What a run did: times [s] (T,), positions [m; ENU] (T, N, 3), last goal [m] (N, 3) (NaN: none)
    and the time [s] it was given (N,), collision radii [m] (N,)."""

    t: np.ndarray
    position: np.ndarray
    goal_m: np.ndarray
    goal_given_s: np.ndarray
    radius_m: np.ndarray


def track_metrics(track: FlownTrack, world: World, tolerance_m: float) -> list[dict[str, Any]]:
    """One dict per agent: reached goal, time to goal [s] after it was given, path length [m], min clearance to
    obstacles [m] (surface to safety sphere), min distance to another agent [m] (centres), collisions (entries)."""
    t, position = track.t, track.position
    N = position.shape[1]
    collisions = track_collisions(world, position, track.radius_m)
    clearance, gap = collisions.obstacle_clearance_m, collisions.centre_distance_m
    metrics = []
    for i in range(N):
        goal, given = track.goal_m[i], track.goal_given_s[i]
        reached, time_to_goal = False, None
        if np.all(np.isfinite(goal)):
            after = t >= given
            at_goal = after & (np.linalg.norm(position[:, i] - goal, axis=1) <= tolerance_m)
            reached = bool(at_goal.any())
            time_to_goal = float(t[int(np.argmax(at_goal))] - given) if reached else None
        metrics.append({
            "reached_goal": reached,
            "time_to_goal_s": time_to_goal,
            "path_length_m": float(np.sum(np.linalg.norm(np.diff(position[:, i], axis=0), axis=1))),
            "min_obstacle_clearance_m": float(np.min(clearance[:, i])),
            "min_inter_agent_distance_m": float(np.min(gap[:, i])) if N > 1 else None,
            "collisions": int(collisions.obstacle_entries[i] + np.sum(collisions.agent_entries[i])),
        })
    return metrics


def goals_from_commands(commands: list[tuple[float, dict[str, Any]]], ids: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Each agent's last accepted goal [m] (N, 3) and when it was given [s] (N,), from recorded command payloads."""
    column = {agent_id: i for i, agent_id in enumerate(ids)}
    goal = np.full((len(ids), 3), np.nan)
    given = np.full(len(ids), np.nan)
    for t, payload in commands:
        if payload["command"].get("command") != "goal":
            continue
        for outcome in payload["result"].get("outcomes", []):
            row = column.get(str(outcome["id"]))
            if row is not None and outcome["accepted"] and outcome.get("goal_m") is not None:
                goal[row], given[row] = outcome["goal_m"], t
    return goal, given


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "inf" if np.isinf(value) else f"{value:.2f}"
    return str(value)


def comparison_table(ids: list[str], left: list[dict[str, Any]], right: list[dict[str, Any]],
                     titles: tuple[str, str]) -> str:
    """Side-by-side text table: one block per agent, one row per metric."""
    width = max(len(name) for name in METRIC_NAMES) + 2
    lines = [f"{'agent / metric':<{width + 6}}{titles[0]:>28}{titles[1]:>28}"]
    for agent_id, a, b in zip(ids, left, right, strict=True):
        lines.append(f"agent {agent_id}")
        for name in METRIC_NAMES:
            mark = "" if _cell(a[name]) == _cell(b[name]) else "  *"
            lines.append(f"      {name:<{width}}{_cell(a[name]):>28}{_cell(b[name]):>28}{mark}")
    return "\n".join(lines)
