"""The planner interface (DESIGN §4): world + agent states + goals -> per-agent references.

Every planner keeps one reference trajectory per agent and is driven by two calls from
the server's clock (or a headless runner):

- `update(inputs)` at the planning rate (10 Hz in the server): replan where needed,
  return per-agent statuses;
- `sample(time_s)` at the control rate (50 Hz): the references of all N agents at once,
  vectorized, as one `TrajectorySample` with arrays (N, ...).

Agents the planner does not control (inactive: on the ground, in estop, link lost) are
still passed in: their positions are obstacles for the others. Their reference is a hold
at their current position.
"""

from __future__ import annotations

import dataclasses
import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from gcs.types import TrajectorySample


class PlanStatus(enum.IntEnum):
    """Outcome of planning for one agent."""

    IDLE = 0
    """No goal, or not controlled by the planner: holding position."""
    TRACKING = 1
    """Following a valid plan towards its goal."""
    REACHED = 2
    """At its goal (within the planner's tolerance), holding there."""
    NO_PATH = 3
    """No collision-free path to the goal exists in what the agent knows: holding position."""
    REJECTED = 4
    """The goal itself is invalid (inside an obstacle, outside the geofence): holding position."""


@dataclass(frozen=True, slots=True)
class PlanningInput:
    """What a planner sees at one planning tick; arrays have one row per agent.

    Attributes:
        time_s: current time [s] on the server's (or simulation's) clock.
        position: [m; ENU], (N, 3).
        velocity: [m/s; ENU], (N, 3).
        yaw: [rad], (N,).
        goal: goal position [m; ENU], (N, 3); NaN rows for agents without a goal.
        active: (N,) bool, agents the planner should move.
        radius: collision radius of each agent [m], (N,).
        static: (N,) bool, agents to treat as static obstacles (e.g. link lost).
    """

    time_s: float
    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray
    goal: np.ndarray
    active: np.ndarray
    radius: np.ndarray
    static: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def count(self) -> int:
        return int(self.position.shape[0])

    @property
    def controlled(self) -> np.ndarray:
        """(N,) bool: the agents the planner moves, the active ones that are not static."""
        static = self.static if self.static.size else np.zeros(self.count, dtype=bool)
        return np.asarray(self.active, dtype=bool) & ~static

    def check_count(self, count: int) -> None:
        """ValueError unless these are the inputs of the `count` agents a planner was built for."""
        if self.count != count:
            raise ValueError(f"planner built for {count} agents, got inputs for {self.count}")


@dataclass(frozen=True, slots=True)
class PlanUpdate:
    """Result of one `update`: statuses (N,) of PlanStatus values and a message per agent ('' when none)."""

    status: np.ndarray
    messages: tuple[str, ...]
    replanned: np.ndarray
    """(N,) bool: agents whose trajectory changed in this update."""


class Planner(ABC):
    """Base of all planners; subclasses are registered by name in `gcs.planning.registry`."""

    name: str = ""

    @abstractmethod
    def update(self, inputs: PlanningInput) -> PlanUpdate:
        """Replan where needed (goal changed, path invalidated, neighbours moved)."""

    @abstractmethod
    def sample(self, time_s: float) -> TrajectorySample:
        """References of all agents at `time_s`, arrays (N, 3) and (N,)."""

    def preview(self, agent: int, horizon_s: float = 5.0, points: int = 50) -> np.ndarray:
        """The planned path of one agent from now on, (points, 3) [m], for drawing. Default: none."""
        return np.zeros((0, 3))

    def sample_times(self, times_s: np.ndarray) -> TrajectorySample:
        """References of all agents at several times (T,) [s]: arrays (T, N, 3) and (T, N). Default: `sample` each."""
        samples = [self.sample(float(t)) for t in np.asarray(times_s, dtype=float)]
        return TrajectorySample.stack(
            [dataclasses.replace(s, yaw=np.broadcast_to(s.yaw, s.position.shape[:-1])) for s in samples]
        )

    def previews(self, count: int, horizon_s: float = 5.0, points: int = 50) -> tuple[np.ndarray, ...]:
        """`preview` of agents 0..count-1. Default: one call per agent."""
        return tuple(self.preview(agent, horizon_s, points) for agent in range(count))

    def prepare(self, radius_m: np.ndarray) -> None:
        """Build ahead what the first `update` needs for agents of these radii (N,) [m]; default: nothing.

        The server calls it before its loops start, so a slow first update (grids, distance
        fields) does not cost planning ticks.
        """
        return

    def set_update_budget(self, budget_s: float | None) -> None:
        """Ask `update` to take about at most `budget_s` [s] of wall time (None: no bound).

        Planners whose update is cheap ignore it (the default); `pipeline` spreads replans over updates.
        """
        return
