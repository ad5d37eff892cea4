"""Reynolds leader-follower swarm with delayed neighbour states (IGCSF, DESIGN §4).

For follower i, with r_ij = p_j(t - tau) - p_i(t) over the neighbours j within r_max and
r_mig = p_leader(t - tau) - p_i(t):

    Y_i = -k_sep sum_j r_ij / |r_ij|^2 + k_coh sum_j r_ij + k_mig r_mig / |r_mig|

(separation, cohesion, migration; gains 0.5, 0.15, 0.8 in IGCSF). Y_i is the follower's
velocity command [m/s], clipped to `max_speed_m_s`. The leader (agent `leader`) flies to its
goal at `leader_speed_m_s` (slowing within `slowdown_radius_m`). Followers see the others
through a history buffer of the planning-rate states, delayed by `delay_s` (IGCSF tested
0.15 s and 0.3 s), interpolated linearly; before enough history exists the oldest sample is
used. References: position = p + v_cmd (t - t_update), velocity = v_cmd, acceleration 0.
Followers' own goals are ignored (they follow the leader); they report TRACKING while the
leader flies, REACHED with it. Vectorized over all agents (dense (N, N) pairs).
"""

from __future__ import annotations

from collections import deque
from typing import Literal

import numpy as np
from pydantic import Field

from gcs.planning.base import Planner, PlanningInput, PlanStatus, PlanUpdate
from gcs.planning.config import NonNegativeFloat, PlannerConfig, PositiveFloat
from gcs.types import TrajectorySample
from gcs.virtual_world.goals import goal_rejection
from gcs.virtual_world.world import World

_TINY_M = 1e-6
"""Distances below this [m] count as zero."""


class ReynoldsConfig(PlannerConfig):
    """Parameters of the `reynolds` planner (configs/planners/reynolds.yaml)."""

    planner: Literal["reynolds"] = "reynolds"
    leader: int = Field(default=0, ge=0)
    r_max_m: PositiveFloat = 3.0
    k_sep: NonNegativeFloat = 0.5
    k_coh: NonNegativeFloat = 0.15
    k_mig: NonNegativeFloat = 0.8
    delay_s: NonNegativeFloat = 0.15
    leader_speed_m_s: PositiveFloat = 1.0
    slowdown_radius_m: PositiveFloat = 2.0
    max_speed_m_s: PositiveFloat = 2.0
    goal_tolerance_m: PositiveFloat = 0.3
    history_s: PositiveFloat = 2.0
    """Length of the state history kept for the delay [s] (>= delay_s)."""


def follower_commands(
    position: np.ndarray, delayed: np.ndarray, leader: int, r_max: float, k_sep: float, k_coh: float, k_mig: float
) -> np.ndarray:
    """Y_i (N, 3) [m/s] of the IGCSF law for every agent (the leader's row is meaningless).

    Args:
        position: current own positions (N, 3) [m].
        delayed: the positions the agents perceive of each other (N, 3) [m], t - tau.
    """
    n = position.shape[0]
    r = delayed[None, :, :] - position[:, None, :]  # r_ij, (N, N, 3)
    distance = np.linalg.norm(r, axis=-1)
    neighbour = (distance < r_max) & (distance > _TINY_M) & ~np.eye(n, dtype=bool)
    safe = np.where(neighbour, distance, 1.0)
    separation = -k_sep * np.sum(np.where(neighbour[..., None], r / safe[..., None] ** 2, 0.0), axis=1)
    cohesion = k_coh * np.sum(np.where(neighbour[..., None], r, 0.0), axis=1)
    to_leader = delayed[leader] - position
    norm = np.linalg.norm(to_leader, axis=1, keepdims=True)
    migration = k_mig * to_leader / np.maximum(norm, _TINY_M)
    return separation + cohesion + migration


class ReynoldsPlanner(Planner):
    """Leader-follower Reynolds swarm (see module doc)."""

    name = "reynolds"

    def __init__(self, world: World, config: ReynoldsConfig, *, count: int, seed: int = 0) -> None:
        if config.leader >= count:
            raise ValueError(f"leader {config.leader} is not one of the {count} agents")
        if config.history_s < config.delay_s:
            raise ValueError("history_s must be at least delay_s")
        self.world, self.config, self.count = world, config, count
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self._anchor = np.zeros((count, 3))
        self._velocity = np.zeros((count, 3))
        self._yaw = np.zeros(count)
        self._time_s = 0.0
        self._goal = np.full(3, np.nan)
        self._status = np.full(count, PlanStatus.IDLE, dtype=np.int64)
        self._messages = [""] * count

    def _delayed(self, t: float) -> np.ndarray:
        """Positions at t - delay_s from the history, linearly interpolated, (N, 3)."""
        target = t - self.config.delay_s
        times = np.array([s for s, _ in self._history])
        states = np.stack([p for _, p in self._history])
        if target <= times[0]:
            return states[0]
        k = min(int(np.searchsorted(times, target)), len(times) - 1)
        t0, t1 = times[k - 1], times[k]
        w = 0.0 if t1 <= t0 else (target - t0) / (t1 - t0)
        return (1.0 - w) * states[k - 1] + w * states[k]

    def update(self, inputs: PlanningInput) -> PlanUpdate:
        """One step of the leader-follower law for all agents."""
        inputs.check_count(self.count)
        c = self.config
        t = float(inputs.time_s)
        self._time_s = t
        self._history.append((t, np.asarray(inputs.position, dtype=float).copy()))
        while len(self._history) > 2 and self._history[1][0] <= t - c.history_s:
            self._history.popleft()
        delayed = self._delayed(t)
        controlled = inputs.controlled
        goal = np.asarray(inputs.goal[c.leader], dtype=float)
        if not np.array_equal(goal, self._goal, equal_nan=True):
            self._goal = goal.copy()
            finite = bool(np.all(np.isfinite(goal)))
            reason = goal_rejection(self.world, goal, float(inputs.radius[c.leader])) if finite else None
            self._messages = [reason or ""] * self.count
        command = follower_commands(inputs.position, delayed, c.leader, c.r_max_m, c.k_sep, c.k_coh, c.k_mig)
        leader_ok = bool(np.all(np.isfinite(goal))) and not self._messages[c.leader]
        to_goal = (goal - inputs.position[c.leader]) if leader_ok else np.zeros(3)
        distance = float(np.linalg.norm(to_goal))
        speed = c.leader_speed_m_s * min(1.0, distance / c.slowdown_radius_m)
        command[c.leader] = speed * to_goal / max(distance, _TINY_M)
        norm = np.linalg.norm(command, axis=1, keepdims=True)
        command *= np.minimum(1.0, c.max_speed_m_s / np.maximum(norm, _TINY_M))
        command[~controlled] = 0.0
        if not leader_ok:
            command[:] = 0.0
        self._anchor, self._velocity = inputs.position.copy(), command
        self._yaw = np.asarray(inputs.yaw, dtype=float).copy()
        if self._messages[c.leader]:
            self._status[:] = PlanStatus.REJECTED
        elif not leader_ok:
            self._status[:] = PlanStatus.IDLE
        else:
            done = distance <= c.goal_tolerance_m
            self._status[:] = PlanStatus.REACHED if done else PlanStatus.TRACKING
        self._status[~controlled] = PlanStatus.IDLE
        return PlanUpdate(self._status.copy(), tuple(self._messages), np.ones(self.count, dtype=bool))

    def sample(self, time_s: float) -> TrajectorySample:
        elapsed = max(time_s - self._time_s, 0.0)
        return TrajectorySample(
            position=self._anchor + self._velocity * elapsed,
            velocity=self._velocity.copy(),
            acceleration=np.zeros_like(self._velocity),
            yaw=self._yaw.copy(),
        )

    def preview(self, agent: int, horizon_s: float = 5.0, points: int = 50) -> np.ndarray:
        return self._anchor[agent] + np.linspace(0.0, horizon_s, points)[:, None] * self._velocity[agent]
