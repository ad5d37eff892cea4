"""`direct`: the straight-line test planner.

It ignores obstacles and other agents: each agent with a new goal flies a straight
minimum-jerk segment (5th-order smoothstep) from where it is to its goal at a cruise speed.
Tests use it where the path does not matter; it never avoids anything, so it is no planner
for a world with obstacles (the planners of `gcs.planning.registry` are).
"""

from __future__ import annotations

import numpy as np

from gcs.planning.base import Planner, PlanningInput, PlanStatus, PlanUpdate
from gcs.types import TrajectorySample

DIRECT_PLANNER_NAME = "direct"
DEFAULT_CRUISE_SPEED_M_S = 1.0


class DirectFallbackPlanner(Planner):
    """Straight minimum-jerk segments to the goals; obstacle-blind (a test planner).

    Args:
        count: number of agents.
        cruise_speed_m_s: mean speed along a segment [m/s].
    """

    name = DIRECT_PLANNER_NAME

    def __init__(self, count: int, cruise_speed_m_s: float = DEFAULT_CRUISE_SPEED_M_S) -> None:
        if not cruise_speed_m_s > 0.0:
            raise ValueError("cruise_speed_m_s must be > 0")
        self.cruise_speed_m_s = cruise_speed_m_s
        self._start = np.zeros((count, 3))
        self._end = np.zeros((count, 3))
        self._t0 = np.zeros(count)
        self._duration = np.ones(count)
        self._yaw = np.zeros(count)
        self._goal = np.full((count, 3), np.nan)
        self._time_s = 0.0

    def update(self, inputs: PlanningInput) -> PlanUpdate:
        n = inputs.count
        self._time_s = inputs.time_s
        has_goal = ~np.isnan(inputs.goal[:, 0])
        new_goal = inputs.active & has_goal & ~np.all(np.isclose(inputs.goal, self._goal, equal_nan=True), axis=1)
        inactive = ~inputs.active | ~has_goal
        replanned = new_goal | (inactive & ~np.isnan(self._goal[:, 0]))
        for rows, end in ((new_goal, inputs.goal), (inactive, inputs.position)):
            if rows.any():
                distance = np.linalg.norm(end[rows] - inputs.position[rows], axis=1)
                self._start[rows] = inputs.position[rows]
                self._end[rows] = end[rows]
                self._t0[rows] = inputs.time_s
                self._duration[rows] = np.maximum(1.875 * distance / self.cruise_speed_m_s, 0.5)
                self._yaw[rows] = inputs.yaw[rows]
        self._goal = np.where(new_goal[:, None], inputs.goal, self._goal)
        self._goal[inactive] = np.nan
        status = np.full(n, PlanStatus.IDLE, dtype=np.int8)
        arrived = np.linalg.norm(inputs.position - self._end, axis=1) < 0.15
        status[inputs.active & has_goal] = PlanStatus.TRACKING
        status[inputs.active & has_goal & arrived] = PlanStatus.REACHED
        return PlanUpdate(status=status, messages=("",) * n, replanned=replanned)

    def sample(self, time_s: float) -> TrajectorySample:
        u = np.clip((time_s - self._t0) / self._duration, 0.0, 1.0)[:, None]
        delta = self._end - self._start
        # s(u) = 10u^3 - 15u^4 + 6u^5: zero velocity and acceleration at both ends.
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
        ds = 30.0 * u**2 * (1.0 - u) ** 2 / self._duration[:, None]
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / self._duration[:, None] ** 2
        return TrajectorySample(
            position=self._start + s * delta,
            velocity=ds * delta,
            acceleration=dds * delta,
            yaw=self._yaw.copy(),
        )

    def preview(self, agent: int, horizon_s: float = 5.0, points: int = 50) -> np.ndarray:
        if np.isnan(self._goal[agent, 0]):
            return np.zeros((0, 3))
        times = np.linspace(self._time_s, self._t0[agent] + self._duration[agent], points)
        u = np.clip((times - self._t0[agent]) / self._duration[agent], 0.0, 1.0)[:, None]
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
        return self._start[agent] + s * (self._end[agent] - self._start[agent])
