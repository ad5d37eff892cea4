"""A recorded session as a timeline for replay: states by time, who the agents were, the world, events.

Pure with respect to the UI: `gcs.ui.replay` draws `frame(t)` with the live view's scene
code. Works on files cut off by a crash (`SessionData.complete` is False): everything
that could be read is there, and `notice` says where the file ends.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.agents.registry import AgentInfo, AgentRegistry
from gcs.recording import schemas
from gcs.recording.reader import RecordingError, SessionData, StateSeries, read_session
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import WorldFile, build_world, load_world

JUMP_KINDS = ("command", "estop", "collision", "link_lost", "error")
"""Event kinds the replay can jump to."""


@dataclass(frozen=True, slots=True)
class TimelineEvent:
    """Something to jump to: station time [s], kind (one of JUMP_KINDS) and a one-line description."""

    time_s: float
    kind: str
    text: str


@dataclass(frozen=True, slots=True)
class Frame:
    """The swarm at one recorded instant, arrays (N, ...)."""

    index: int
    time_s: float
    position_m: np.ndarray
    quaternion: np.ndarray
    colliding: np.ndarray
    goal_m: np.ndarray
    flight_states: list[str]


@dataclass(frozen=True)
class Timeline:
    """A session prepared for replay.

    Attributes:
        data: the decoded session.
        states: agent states (T, N, ...).
        registry: the agents as the live view knows them (ids, kinds, vehicles, radii).
        world: the recorded world (rebuilt from the recorded world file).
        events: jump targets in time order.
        colliding: (T, N) bool from the collision events.
        goal_m: (T, N, 3) the goal each agent had (NaN: none), from the commands' results.
    """

    data: SessionData
    states: StateSeries
    registry: AgentRegistry
    world: World
    events: tuple[TimelineEvent, ...]
    colliding: np.ndarray
    goal_m: np.ndarray

    @property
    def start_s(self) -> float:
        return float(self.states.t[0])

    @property
    def end_s(self) -> float:
        return float(self.states.t[-1])

    @property
    def notice(self) -> str:
        """'' for a complete file, else what happened to it."""
        if self.data.complete:
            return ""
        return f"cut off (no footer: {self.data.error}); showing what was recorded up to {self.end_s:.2f} s"

    def frame(self, time_s: float) -> Frame:
        """The last recorded states at or before `time_s` (sample and hold)."""
        i = self.states.at(time_s)
        s = self.states
        return Frame(i, float(s.t[i]), s.position[i], s.quaternion[i], self.colliding[i], self.goal_m[i],
                     [str(v) for v in s.flight_states[i]])


def load_timeline(path: str) -> Timeline:
    """Read a session file (complete or cut off) into a `Timeline`."""
    data = read_session(path)
    states = data.states()
    return Timeline(data, states, _registry(data, states), _world(data), _events(data), *_flags(data, states))


def _registry(data: SessionData, states: StateSeries) -> AgentRegistry:
    meta = data.payloads(schemas.AGENTS)
    n = len(states.ids)
    if meta:
        m = meta[-1]
        kinds, vehicles, radius = m["kinds"], m["vehicles"], m["radius"]
    else:  # a file cut off before the meta message: draw them as virtual agents of a default size
        kinds, vehicles, radius = ["virtual"] * n, ["?"] * n, [0.1] * n
    agents = [
        AgentInfo(agent_id=int(agent_id), name=f"{kind[:4]}-{agent_id}", kind=kind, vehicle=vehicle,
                  collision_radius_m=float(r), backend="replay")
        for agent_id, kind, vehicle, r in zip(states.ids, kinds, vehicles, radius, strict=True)
    ]
    return AgentRegistry(agents)


def _world(data: SessionData) -> World:
    payloads = data.payloads(schemas.WORLD)
    if not payloads:
        raise RecordingError(f"{data.path}: no world recorded")
    world = payloads[-1]
    if "file" in world:
        return build_world(WorldFile.model_validate(world["file"]), f"{data.path}: recorded world")
    return load_world(world["name"])


def _describe_command(payload: dict[str, Any]) -> str:
    command = payload["command"]
    name = command.get("command", "?")
    agents = command.get("agent_ids")
    who = "all" if agents is None else ",".join(str(a) for a in agents)
    goal = command.get("goal_m")
    where = f" to ({', '.join(f'{v:.1f}' for v in goal)})" if goal else ""
    extra = f" {command['name']}" if "name" in command else ""
    error = payload["result"].get("error")
    return f"{name}{extra} [{who}]{where} from {payload['source']}" + (f": refused ({error})" if error else "")


def _events(data: SessionData) -> tuple[TimelineEvent, ...]:
    events = []
    for t, payload in data.messages.get(schemas.COMMANDS, []):
        kind = "estop" if payload["command"].get("command") == "estop" else "command"
        events.append(TimelineEvent(t, kind, _describe_command(payload)))
    for t, payload in data.messages.get(schemas.EVENTS, []):
        kind, body = payload["kind"], payload["data"]
        if kind in ("collision", "link_lost"):
            events.append(TimelineEvent(t, kind, f"{kind.replace('_', ' ')}: agent(s) {', '.join(body['agents'])}"))
        elif kind == "station" and body.get("level") == "error":
            events.append(TimelineEvent(t, "error", body["text"]))
    return tuple(sorted(events, key=lambda e: e.time_s))


def _flags(data: SessionData, states: StateSeries) -> tuple[np.ndarray, np.ndarray]:
    """Collision flags and goals at every state time, by sample-and-hold of the events and commands."""
    n = len(states.ids)
    column = {agent_id: i for i, agent_id in enumerate(states.ids)}
    changes: list[tuple[float, str, Any]] = []
    for t, payload in data.messages.get(schemas.EVENTS, []):
        if payload["kind"] in ("collision", "collision_end"):
            changes.append((t, payload["kind"], payload["data"]["agents"]))
    for t, payload in data.messages.get(schemas.COMMANDS, []):
        name = payload["command"].get("command")
        for outcome in payload["result"].get("outcomes", []):
            if outcome["accepted"] and name in ("goal", "land", "estop"):
                changes.append((t, name, (str(outcome["id"]), outcome.get("goal_m"))))
    changes.sort(key=lambda c: c[0])
    colliding = np.zeros((len(states.t), n), dtype=bool)
    goals = np.full((len(states.t), n, 3), np.nan)
    now_colliding, now_goal = np.zeros(n, dtype=bool), np.full((n, 3), np.nan)
    cursor = 0
    for row, t in enumerate(states.t):
        while cursor < len(changes) and changes[cursor][0] <= t:
            _, kind, value = changes[cursor]
            if kind in ("collision", "collision_end"):
                now_colliding[[column[a] for a in value if a in column]] = kind == "collision"
            elif value[0] in column:
                now_goal[column[value[0]]] = value[1] if kind == "goal" and value[1] is not None else np.nan
            cursor += 1
        colliding[row], goals[row] = now_colliding, now_goal
    return colliding, goals
