"""The agent registry: who the agents are (id, kind, vehicle, collision radius), in fleet order.

Every array the station keeps is indexed by the registry's order; ids are what users see
(REST paths, UI labels, error messages). Kinds: `physical` (a real drone, or a simulated
stand-in for one) and `virtual` (exists only in the simulation).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

AgentKind = Literal["physical", "virtual"]
AGENT_KINDS: tuple[AgentKind, ...] = ("physical", "virtual")


class UnknownAgentError(KeyError):
    """An agent id that is not in the registry; the message lists the known ids."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True, slots=True)
class AgentInfo:
    """Static description of one agent.

    Attributes:
        agent_id: unique id shown to users.
        name: display name ("phys-0").
        kind: "physical" or "virtual".
        vehicle: vehicle config name ("nuswarm").
        collision_radius_m: radius of its safety sphere [m].
        backend: name of the backend that flies it ("sim", later "mavlink", ...).
        stand_in: True for a simulated agent standing in for a physical drone.
    """

    agent_id: int
    name: str
    kind: AgentKind
    vehicle: str
    collision_radius_m: float
    backend: str
    stand_in: bool = False

    def __post_init__(self) -> None:
        if self.kind not in AGENT_KINDS:
            raise ValueError(f"agent {self.agent_id}: kind must be one of {AGENT_KINDS}, got {self.kind!r}")
        if not self.collision_radius_m > 0.0:
            raise ValueError(f"agent {self.agent_id}: collision_radius_m must be > 0")


class AgentRegistry:
    """Agents in fleet order, with id <-> index lookups and selections as (N,) masks."""

    def __init__(self, agents: Sequence[AgentInfo]) -> None:
        if not agents:
            raise ValueError("a swarm needs at least one agent")
        self.agents: tuple[AgentInfo, ...] = tuple(agents)
        self._index = {agent.agent_id: index for index, agent in enumerate(self.agents)}
        if len(self._index) != len(self.agents):
            raise ValueError("agent ids must be unique")
        self.ids: list[int] = [agent.agent_id for agent in self.agents]
        self.radius_m = np.array([agent.collision_radius_m for agent in self.agents])
        self.physical = np.array([agent.kind == "physical" for agent in self.agents])

    @property
    def count(self) -> int:
        return len(self.agents)

    def __len__(self) -> int:
        return len(self.agents)

    def index_of(self, agent_id: int) -> int:
        """Fleet index of `agent_id`; UnknownAgentError if there is none."""
        try:
            return self._index[agent_id]
        except KeyError:
            raise UnknownAgentError(
                f"unknown agent {agent_id}; known agents: {', '.join(str(i) for i in self.ids)}"
            ) from None

    def info(self, agent_id: int) -> AgentInfo:
        return self.agents[self.index_of(agent_id)]

    def select(self, agent_ids: Iterable[int] | None) -> np.ndarray:
        """(N,) bool mask of `agent_ids`, or of every agent for None; unknown ids raise UnknownAgentError."""
        mask = np.zeros(self.count, dtype=bool)
        if agent_ids is None:
            mask[:] = True
            return mask
        for agent_id in agent_ids:
            mask[self.index_of(agent_id)] = True
        return mask
