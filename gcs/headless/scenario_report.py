"""Metrics and the top-view plot of a scenario run (issue #3: metrics JSON + PNG).

Per agent: reached goal, time to goal, path length, minimum clearance to obstacles
(surface to the agent's collision sphere; < 0 is a collision), minimum distance to any
other agent (centre to centre), and the number of collisions (entries into an obstacle or
into another agent's sphere, r_i + r_j, counted as rising edges at the control rate).
Planner: number of update calls and wall time per call (p50, p95, max) and, where the
planner reports them, per single-agent replan.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from gcs.headless.scenario import ScenarioRun
from gcs.planning.base import PlanStatus
from gcs.virtual_world.collision import track_collisions


def _timing(values_s: np.ndarray) -> dict[str, float | int]:
    if values_s.size == 0:
        return {"calls": 0, "p50_ms": 0.0, "p95_ms": 0.0, "max_ms": 0.0}
    ms = 1000.0 * values_s
    return {
        "calls": int(values_s.size),
        "p50_ms": float(np.percentile(ms, 50)),
        "p95_ms": float(np.percentile(ms, 95)),
        "max_ms": float(np.max(ms)),
    }


def compute_metrics(run: ScenarioRun) -> dict[str, Any]:
    """The metrics dictionary (JSON-ready) of a run."""
    T, N, _ = run.position.shape
    collisions = track_collisions(run.world, run.position, run.radius)
    clearance, gap = collisions.obstacle_clearance_m, collisions.centre_distance_m
    pair_collisions, obstacle_collisions = collisions.agent_entries, collisions.obstacle_entries
    tolerance = run.spec.goal_tolerance_m
    agents = []
    final_status = run.status[-1]
    for i in range(N):
        goal = run.goal[i]
        has_goal = bool(np.all(np.isfinite(goal)))
        at_goal = np.linalg.norm(run.position[:, i] - goal, axis=1) <= tolerance if has_goal else np.zeros(T, bool)
        reached = bool(at_goal[-1]) if has_goal else final_status[i] == PlanStatus.REACHED
        first = int(np.argmax(at_goal)) if at_goal.any() else -1
        agents.append(
            {
                "agent": i,
                "reached_goal": bool(reached),
                "time_to_goal_s": float(run.t[first]) if reached and first >= 0 else None,
                "path_length_m": float(np.sum(np.linalg.norm(np.diff(run.position[:, i], axis=0), axis=1))),
                "min_obstacle_clearance_m": float(np.min(clearance[:, i])),
                "min_inter_agent_distance_m": float(np.min(gap[:, i])) if N > 1 else None,
                "collisions": int(obstacle_collisions[i] + np.sum(pair_collisions[i])),
                "obstacle_collisions": int(obstacle_collisions[i]),
                "agent_collisions": int(np.sum(pair_collisions[i])),
                "final_status": PlanStatus(int(final_status[i])).name,
                "message": run.messages[i],
            }
        )
    pair_total = int(np.sum(np.triu(pair_collisions, 1)))
    return {
        "scenario": run.spec.name,
        "world": run.world.name,
        "planner": run.spec.planner,
        "controller": run.spec.controller if run.spec.dynamics == "quadrotor" else None,
        "dynamics": run.spec.dynamics,
        "agents": N,
        "simulated_s": float(run.t[-1]),
        "wall_s": float(run.wall_s),
        "real_time_factor": float(run.t[-1] / run.wall_s) if run.wall_s > 0 else None,
        "all_reached": all(a["reached_goal"] for a in agents),
        "total_collisions": int(np.sum(obstacle_collisions)) + pair_total,
        "min_obstacle_clearance_m": float(np.min(clearance)),
        "min_inter_agent_distance_m": float(np.min(gap)) if N > 1 else None,
        "planner_timing": {
            "update": _timing(run.planner_call_s),
            "agent_replan": _timing(run.replan_s),
            **({"sensing": _timing(run.sensing_s)} if run.sensing_s.size else {}),
        },
        "per_agent": agents,
    }


def plot_top_view(run: ScenarioRun, path: Path) -> None:
    """Top view (x-y) of the obstacles, flown paths (solid), references (dotted), starts (o), goals (x), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    figure, axes = plt.subplots(figsize=(8, 8))
    world = run.world
    for (x, y), r in zip(world.cylinders.center_xy_m, world.cylinders.radius_m, strict=True):
        axes.add_patch(Circle((x, y), r, color="0.4"))
    for centre, r in zip(world.spheres.center_m, world.spheres.radius_m, strict=True):
        axes.add_patch(Circle((centre[0], centre[1]), r, color="0.55"))
    for centre, half, yaw in zip(world.boxes.center_m, world.boxes.half_size_m, world.boxes.yaw_rad, strict=True):
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half[:2]
        rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        axes.add_patch(Polygon(corners @ rotation.T + centre[:2], color="0.55"))
    fence = world.geofence.vertices_xy_m
    axes.plot(*np.vstack([fence, fence[:1]]).T, "k--", linewidth=0.8)
    colours = plt.get_cmap("tab10")
    for i in range(run.position.shape[1]):
        colour = colours(i % 10)
        axes.plot(run.reference[:, i, 0], run.reference[:, i, 1], color=colour, linewidth=0.6, linestyle=":")
        axes.plot(run.position[:, i, 0], run.position[:, i, 1], color=colour, linewidth=1.2)
        axes.plot(*run.position[0, i, :2], "o", color=colour)
        if np.all(np.isfinite(run.goal[i])):
            axes.plot(*run.goal[i, :2], "x", color=colour, markersize=9)
    low, high = run.position.reshape(-1, 3).min(axis=0), run.position.reshape(-1, 3).max(axis=0)
    pad = 2.0
    axes.set_xlim(low[0] - pad, high[0] + pad)
    axes.set_ylim(low[1] - pad, high[1] + pad)
    axes.set_aspect("equal")
    axes.set_xlabel("x east [m]")
    axes.set_ylabel("y north [m]")
    axes.set_title(f"{run.spec.name}: {run.spec.planner}, {run.position.shape[1]} agents")
    axes.grid(True, linewidth=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def write_report(run: ScenarioRun, out_dir: Path) -> tuple[Path, Path]:
    """Write `<name>_metrics.json` and `<name>_top_view.png` into `out_dir`; returns both paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics_path = out_dir / f"{run.spec.name}_metrics.json"
    image_path = out_dir / f"{run.spec.name}_top_view.png"
    metrics_path.write_text(json.dumps(compute_metrics(run), indent=2))
    plot_top_view(run, image_path)
    return metrics_path, image_path
