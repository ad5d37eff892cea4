"""The mocap interface: poses by rigid-body name, the name -> agent map and dropout detection."""

from __future__ import annotations

import math
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np


@dataclass(frozen=True, slots=True)
class MocapPose:
    """One rigid body at `time_s` [s, monotonic receive time].

    position_m: [m; ENU world] (3,); quaternion: wxyz body(FLU)->world (4,).
    """

    name: str
    position_m: np.ndarray
    quaternion: np.ndarray
    time_s: float


class MocapEventKind(StrEnum):
    DROPOUT = "dropout"
    """No pose for longer than the timeout: the agent must hold."""
    RESTORED = "restored"


@dataclass(frozen=True, slots=True)
class MocapEvent:
    """A dropout of `rigid_body` (agent `agent_id`) or its end, at `time_s` [s]."""

    kind: MocapEventKind
    agent_id: int
    rigid_body: str
    time_s: float
    silence_s: float = math.nan
    """dropout: how long no pose had come [s]."""

    @property
    def detail(self) -> str:
        """The event as text for the operator."""
        return f"no mocap pose for {self.silence_s:.2f} s" if self.kind == MocapEventKind.DROPOUT else ""


PoseHandler = Callable[[MocapPose], None]


class MocapSource(ABC):
    """A stream of rigid-body poses; `on_pose` handlers run in the source's thread."""

    def __init__(self) -> None:
        self._handlers: list[PoseHandler] = []

    def on_pose(self, handler: PoseHandler) -> None:
        self._handlers.append(handler)

    def _publish(self, pose: MocapPose) -> None:
        for handler in list(self._handlers):
            handler(pose)

    @abstractmethod
    def start(self) -> None:
        """Begin receiving (in a thread)."""

    @abstractmethod
    def close(self) -> None:
        """Stop and release sockets and threads."""


class DropoutMonitor:
    """Latest pose per agent and dropout/restore events (call `check` periodically).

    Args:
        rigid_bodies: rigid-body name -> agent id; other names are ignored.
        dropout_timeout_s: silence that counts as a dropout [s].
        clock: monotonic time [s].
    """

    def __init__(self, rigid_bodies: dict[str, int], dropout_timeout_s: float, clock: Callable[[], float]) -> None:
        self.rigid_bodies = dict(rigid_bodies)
        self.dropout_timeout_s = dropout_timeout_s
        self._clock = clock
        self._lock = threading.Lock()
        self.latest: dict[int, MocapPose] = {}
        self._dropped: set[int] = set()

    def update(self, pose: MocapPose) -> None:
        agent = self.rigid_bodies.get(pose.name)
        if agent is not None:
            with self._lock:
                self.latest[agent] = pose

    def latest_poses(self) -> dict[int, MocapPose]:
        """A copy of the latest pose of every agent seen so far (thread-safe)."""
        with self._lock:
            return dict(self.latest)

    def check(self) -> list[MocapEvent]:
        """Events since the last check: dropouts of agents silent for longer than the timeout, and restores."""
        now = self._clock()
        events: list[MocapEvent] = []
        with self._lock:
            for name, agent in self.rigid_bodies.items():
                pose = self.latest.get(agent)
                silent = pose is None or now - pose.time_s > self.dropout_timeout_s
                if silent and agent not in self._dropped and pose is not None:
                    self._dropped.add(agent)
                    events.append(MocapEvent(MocapEventKind.DROPOUT, agent, name, now, silence_s=now - pose.time_s))
                elif not silent and agent in self._dropped:
                    self._dropped.discard(agent)
                    events.append(MocapEvent(MocapEventKind.RESTORED, agent, name, now))
        return events
