"""3-D artificial potential field planner with combined threats, vertical escape and arc smoothing (APF-3D, DESIGN §4).

Per agent, when its goal changes, the field is followed from the current position:

- attraction F_att = k_a V_a (P_g - P) / |P_g - P|^3 (as DESIGN §4 gives it);
- each threat i (obstacle) inside its influence distance r_i: F_rep = k_r L_i (1/d - 1/r_i) (1/d^2) n,
  with d the distance to the threat's surface (for cylinders: horizontal distance to the axis
  within its height, minus the radius) and n pointing away from it;
- next waypoint P + delta F / |F|.

Threats whose centres are closer than d_judge are merged, recursively (the closest pair first),
into one threat at their gain-weighted common centre, covering both, with gain
L = amplification (L_a + L_b); this removes the local minimum between close obstacles.
Trap escape: when the last `trap_window` steps made less than `trap_progress_m` of progress,
combined threats that end below the ceiling are lowered by dz (the field then lifts the agent
over them), otherwise k_a is reduced by `k_a_reduction`. Waypoints are thinned, corners are
smoothed with spatial arcs (`gcs.planning.paths`), and the path is flown at `speed_m_s`.
A path that does not reach the goal, or any of whose points comes closer than the agent
radius to an obstacle (exact world distance), is refused: NO_PATH and hold, never a straight line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field

from gcs.planning.base import Planner, PlanningInput, PlanStatus, PlanUpdate
from gcs.planning.config import Fraction, NonNegativeFloat, PlannerConfig, PositiveFloat
from gcs.planning.paths import PathBank, smooth_corners, time_path
from gcs.types import TrajectorySample
from gcs.virtual_world.goals import goal_rejection
from gcs.virtual_world.world import World

_TINY = 1e-9


class Apf3dConfig(PlannerConfig):
    """Parameters of the `apf3d` planner (configs/planners/apf3d.yaml)."""

    planner: Literal["apf3d"] = "apf3d"
    k_a: PositiveFloat = 1.0
    v_a: PositiveFloat = 100.0
    """V_a of the attraction [m^2] (with |P_g - P|^-2 it keeps the pull alive far from the goal)."""
    k_r: PositiveFloat = 1.0
    threat_gain: PositiveFloat = 1.0
    """L_i of every single obstacle [-]."""
    influence_m: PositiveFloat = 1.0
    """r_i: repulsion acts within this distance of a threat's surface [m]."""
    d_judge_m: PositiveFloat = 1.0
    amplification: PositiveFloat = 1.5
    step_m: PositiveFloat = 0.1
    """delta [m]."""
    max_steps: int = Field(default=3000, gt=0)
    goal_tolerance_m: PositiveFloat = 0.2
    trap_window: int = Field(default=30, gt=1)
    trap_progress_m: PositiveFloat = 0.3
    dz_m: PositiveFloat = 0.5
    k_a_reduction: Fraction = 0.5
    waypoint_stride: int = Field(default=5, gt=0)
    corner_fraction: PositiveFloat = 0.4
    speed_m_s: PositiveFloat = 1.5
    acceleration_m_s2: PositiveFloat = 2.0
    clearance_margin_m: NonNegativeFloat = 0.05
    """Refuse paths closer than agent radius + this to an obstacle [m]."""


@dataclass
class Threats:
    """K threats as vertical segments with a radius: centre (K, 3), half height (K,), radius (K,), gain (K,)."""

    centre: np.ndarray
    half_height: np.ndarray
    radius: np.ndarray
    gain: np.ndarray

    @staticmethod
    def from_world(world: World, gain: float) -> Threats:
        cyl, box, sph = world.cylinders, world.boxes, world.spheres
        centre = np.concatenate([
            np.column_stack([cyl.center_xy_m, 0.5 * (cyl.z_min_m + cyl.z_max_m)]), box.center_m, sph.center_m])
        half = np.concatenate([0.5 * (cyl.z_max_m - cyl.z_min_m), box.half_size_m[:, 2], np.zeros(sph.count)])
        radius = np.concatenate([cyl.radius_m, np.linalg.norm(box.half_size_m[:, :2], axis=1), sph.radius_m])
        return Threats(centre, half, radius, np.full(centre.shape[0], gain))

    def surface_vectors(self, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance d (K,) [m] from `point` (3,) to each threat surface and unit normals n (K, 3) away from it."""
        closest = self.centre.copy()
        closest[:, 2] = np.clip(point[2], self.centre[:, 2] - self.half_height, self.centre[:, 2] + self.half_height)
        offset = point - closest
        axis_distance = np.linalg.norm(offset, axis=1)
        return axis_distance - self.radius, offset / np.maximum(axis_distance, _TINY)[:, None]


def merge_threats(threats: Threats, d_judge_m: float, amplification: float) -> tuple[Threats, np.ndarray]:
    """Recursively merge the closest pair of threats with horizontal centre distance < d_judge.

    Returns the merged threats and a (K,) bool marking the combined ones.
    """
    centre, half = list(threats.centre), list(threats.half_height)
    radius, gain = list(threats.radius), list(threats.gain)
    combined = [False] * len(centre)
    while len(centre) > 1:
        xy = np.array(centre)[:, :2]
        gap = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        np.fill_diagonal(gap, np.inf)
        a, b = np.unravel_index(int(np.argmin(gap)), gap.shape)
        if gap[a, b] >= d_judge_m:
            break
        weight = gain[a] + gain[b]
        new_centre = (gain[a] * centre[a] + gain[b] * centre[b]) / weight
        low = min(centre[a][2] - half[a], centre[b][2] - half[b])
        high = max(centre[a][2] + half[a], centre[b][2] + half[b])
        new_centre[2] = 0.5 * (low + high)
        new_radius = max(np.linalg.norm(new_centre[:2] - centre[k][:2]) + radius[k] for k in (a, b))
        for k in sorted((a, b), reverse=True):
            for values in (centre, half, radius, gain, combined):
                values.pop(k)
        centre.append(new_centre)
        half.append(0.5 * (high - low))
        radius.append(float(new_radius))
        gain.append(amplification * weight)
        combined.append(True)
    merged = Threats(np.array(centre).reshape(-1, 3), np.array(half), np.array(radius), np.array(gain))
    return merged, np.array(combined, dtype=bool)


def follow_field(
    start: np.ndarray, goal: np.ndarray, threats: Threats, combined: np.ndarray, config: Apf3dConfig, ceiling_m: float
) -> tuple[np.ndarray, bool]:
    """Waypoints (W, 3) [m] from `start` along the field and whether the goal (3,) was reached."""
    c = config
    centre = threats.centre.copy()
    field = Threats(centre, threats.half_height, threats.radius, threats.gain)
    climbable = combined & (centre[:, 2] + threats.half_height + c.dz_m < ceiling_m)
    lowered = np.zeros(centre.shape[0], dtype=bool)
    k_a = c.k_a
    p = start.astype(float).copy()
    points = [p.copy()]
    last_escape = 0
    for step in range(1, c.max_steps + 1):
        to_goal = goal - p
        distance = float(np.linalg.norm(to_goal))
        if distance <= max(c.goal_tolerance_m, c.step_m):
            points.append(goal.copy())
            return np.array(points), True
        force = k_a * c.v_a * to_goal / distance**3
        if centre.shape[0]:
            d, n = field.surface_vectors(p)
            near = d < c.influence_m
            dd = np.maximum(d[near], 1e-3)
            force = force + np.sum((c.k_r * field.gain[near] * (1.0 / dd - 1.0 / c.influence_m) / dd**2)[:, None]
                                   * n[near], axis=0)  # fmt: skip
        p = p + c.step_m * force / max(float(np.linalg.norm(force)), _TINY)
        points.append(p.copy())
        if step - last_escape >= c.trap_window:
            progress = float(np.linalg.norm(points[-1] - points[-c.trap_window]))
            if progress < c.trap_progress_m:
                last_escape = step
                d, _ = field.surface_vectors(p)
                candidates = climbable & ~lowered & (d < c.influence_m)
                if np.any(candidates):
                    centre[candidates, 2] -= c.dz_m  # vertical escape: climb over the combined threat
                    lowered |= candidates
                else:
                    k_a *= c.k_a_reduction
    return np.array(points), False


class Apf3dPlanner(Planner):
    """APF-3D paths per agent, planned when the goal changes (see module doc)."""

    name = "apf3d"

    def __init__(self, world: World, config: Apf3dConfig, *, count: int, seed: int = 0) -> None:
        self.world, self.config, self.count = world, config, count
        single = Threats.from_world(world, config.threat_gain)
        self.threats, self.combined = merge_threats(single, config.d_judge_m, config.amplification)
        self._bank: PathBank | None = None
        self._goal = np.full((count, 3), np.nan)
        self._status = np.full(count, PlanStatus.IDLE, dtype=np.int64)
        self._messages = [""] * count
        self._time_s = 0.0

    def plan_path(self, start: np.ndarray, goal: np.ndarray, radius_m: float) -> tuple[np.ndarray | None, str]:
        """The smoothed path (P, 3) [m] from start to goal, or None with the reason."""
        c = self.config
        ceiling = self.world.geofence.z_max_m
        points, reached = follow_field(start, goal, self.threats, self.combined, c, ceiling)
        if not reached:
            return None, f"potential field did not reach the goal in {c.max_steps} steps (trapped)"
        thinned = np.vstack([points[:-1:c.waypoint_stride], points[-1:]])
        smooth = smooth_corners(thinned, c.corner_fraction)
        arc = np.linalg.norm(np.diff(smooth, axis=0), axis=1)
        dense_count = max(int(np.sum(arc) / 0.05), 2)
        s = np.concatenate([[0.0], np.cumsum(arc)])
        dense = np.stack([np.interp(np.linspace(0, s[-1], dense_count), s, smooth[:, k]) for k in range(3)], axis=1)
        if self.world.obstacle_count and float(np.min(self.world.distance(dense))) < radius_m + c.clearance_margin_m:
            return None, "potential-field path comes too close to an obstacle"
        if not np.all(self.world.geofence.contains(dense)):
            return None, "potential-field path leaves the geofence"
        return smooth, ""

    def update(self, inputs: PlanningInput) -> PlanUpdate:
        """Plan agents whose goal changed; report progress of the others."""
        inputs.check_count(self.count)
        c = self.config
        t = float(inputs.time_s)
        self._time_s = t
        if self._bank is None:
            self._bank = PathBank(np.asarray(inputs.position, dtype=float))
            self._bank.yaw = np.asarray(inputs.yaw, dtype=float).copy()
        replanned = np.zeros(self.count, dtype=bool)
        controlled = inputs.controlled
        reference = self._bank.sample(t)
        for i in range(self.count):
            goal = np.asarray(inputs.goal[i], dtype=float)
            if not controlled[i] or not np.all(np.isfinite(goal)):
                if self._status[i] != PlanStatus.IDLE:
                    hold = inputs.position[i] if not controlled[i] else reference.position[i]
                    self._bank.set(i, (hold[None].repeat(2, 0), np.zeros((2, 3)), np.zeros((2, 3))), t)
                    replanned[i] = True
                self._status[i], self._messages[i], self._goal[i] = PlanStatus.IDLE, "", np.nan
                continue
            if np.array_equal(goal, self._goal[i]):
                if self._status[i] == PlanStatus.TRACKING and t >= self._bank.end_time_s()[i]:
                    self._status[i] = PlanStatus.REACHED
                continue
            self._goal[i] = goal
            replanned[i] = True
            start = reference.position[i]
            rejection = goal_rejection(self.world, goal, float(inputs.radius[i]))
            if rejection is None:
                path, reason = self.plan_path(start, goal, float(inputs.radius[i]))
            else:
                path, reason = None, rejection
            if path is None:
                self._bank.set(i, (start[None].repeat(2, 0), np.zeros((2, 3)), np.zeros((2, 3))), t)
                self._status[i] = PlanStatus.REJECTED if rejection is not None else PlanStatus.NO_PATH
                self._messages[i] = reason
                continue
            position, velocity, acceleration, _ = time_path(path, c.speed_m_s, c.acceleration_m_s2)
            self._bank.set(i, (position, velocity, acceleration), t)
            self._status[i], self._messages[i] = PlanStatus.TRACKING, ""
        return PlanUpdate(self._status.copy(), tuple(self._messages), replanned)

    def sample(self, time_s: float) -> TrajectorySample:
        if self._bank is None:
            raise RuntimeError("call update() before sample(): the planner has not seen the agents yet")
        return self._bank.sample(time_s)

    def preview(self, agent: int, horizon_s: float = 5.0, points: int = 50) -> np.ndarray:
        if self._bank is None:
            return np.zeros((0, 3))
        return self._bank.positions(np.linspace(self._time_s, self._time_s + horizon_s, points))[:, agent]
