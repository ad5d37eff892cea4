"""The one interface every kind of agent is flown through (STYLE 3).

A backend owns a set of agents (a contiguous block of the fleet): it reports their
states and executes what the station decides for them. Simulated agents implement it
with the vectorized simulator (`gcs.agents.simulated`); PX4 over MAVLink, onboard agents
over zenoh and replayed sessions plug in as further backends without touching the
station, the REST API or the UI. The `Fleet` stacks several backends into one (N, ...)
view in registry order.
"""

from __future__ import annotations

import enum
import itertools
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.types import AttitudeTarget, QuadState, TrajectorySample


class MotorMode(enum.IntEnum):
    """What the motors of one agent do until the next setpoint."""

    OFF = 0
    """Rotors stopped (disarmed, emergency stop)."""
    IDLE = 1
    """Armed on the ground: rotors at idle speed."""
    FLY = 2
    """Follow the attitude target (and/or the position reference for autopilots that take one)."""
    AUTOPILOT = 3
    """Airborne and flown by the vehicle's own autopilot (it took over: a failsafe hold or landing).
    Setpoints are still streamed, but the vehicle is not asked to follow them; the next operator
    command that flies the agent (FLY again) takes it back."""


class Autopilot(enum.IntEnum):
    """What an agent's own autopilot does with the station's setpoints (`Telemetry.autopilot`)."""

    FOLLOWING = 0
    """Flies them (PX4 in OFFBOARD; every simulated agent), or sits on the ground disarmed."""
    SWITCHING = 1
    """Asked to fly them, not switched yet (PX4 before OFFBOARD is accepted, or armed on the ground)."""
    HOLDING = 2
    """Flies on its own and holds (PX4's failsafe AUTO.LOITER, or a mode the operator cannot see)."""
    LANDING = 3
    """Lands on its own (PX4 AUTO.LAND)."""


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What a backend knows about its agents now; arrays have one row per agent.

    Attributes:
        state: position, velocity, attitude, body rates, rotor speeds.
        on_ground: (N,) bool, resting on the ground.
        link_ok: (N,) bool, the backend hears from the agent.
        motors_off: (N,) bool, the motors are commanded off.
        motors_off_at_s: (N,) monotonic time [s] of the last motors-off command; NaN if none.
        autopilot: (N,) int8 `Autopilot` values; None = every agent FOLLOWING (simulated agents).
    """

    state: QuadState
    on_ground: np.ndarray
    link_ok: np.ndarray
    motors_off: np.ndarray
    motors_off_at_s: np.ndarray
    autopilot: np.ndarray | None = None

    def autopilot_modes(self) -> np.ndarray:
        """(N,) int8 `Autopilot` values (all FOLLOWING when the backend reports none)."""
        if self.autopilot is None:
            return np.full(self.on_ground.shape[0], Autopilot.FOLLOWING, dtype=np.int8)
        return self.autopilot


class AgentBackend(ABC):
    """A set of agents flown the same way.

    Setpoints arrive once per control tick for all of the backend's agents; `motors_off`
    can arrive at any time and must act before anything else (the e-stop path). It may be
    called from another thread while the server loop is inside `advance` or `send_setpoints`
    (the station calls it from one thread at a time): setpoints that cross it must not turn
    the motors back on.
    """

    name: str = ""
    simulated: bool = False
    """True when the backend advances its own physics (`advance` does work)."""

    @property
    @abstractmethod
    def count(self) -> int:
        """Number of agents it owns."""

    @abstractmethod
    def telemetry(self) -> Telemetry:
        """The latest states of its agents."""

    def state(self) -> QuadState:
        """The latest states alone (`telemetry().state` without the flags), for readers that need no more,
        such as the session recording at 100 Hz; a backend with a cheaper path than `telemetry()` overrides it."""
        return self.telemetry().state

    @abstractmethod
    def send_setpoints(self, attitude: AttitudeTarget, reference: TrajectorySample, mode: np.ndarray) -> None:
        """Setpoints for all its agents: attitude targets, the position references they
        came from (for autopilots that take position targets), and a MotorMode (N,) each."""

    @abstractmethod
    def arm(self, mask: np.ndarray) -> None:
        """Arm the agents in `mask` (N,) bool (motors to idle)."""

    @abstractmethod
    def disarm(self, mask: np.ndarray) -> None:
        """Disarm the agents in `mask` (on the ground)."""

    @abstractmethod
    def motors_off(self, mask: np.ndarray, at_s: float) -> None:
        """Stop the motors of the agents in `mask` now (emergency stop); `at_s` is the monotonic time."""

    def advance(self, steps: int) -> None:  # noqa: B027 - real vehicles move on their own
        """Advance simulated physics by `steps` physics steps; a no-op for real vehicles."""

    def holding(self) -> np.ndarray:
        """(N,) bool: agents the backend holds in place on its own (e.g. a mocap dropout); the planner
        treats them as static obstacles. Default: none."""
        return np.zeros(self.count, dtype=bool)

    def status_reasons(self) -> list[str]:
        """Per agent, why it is not flying normally ("mocap dropout: ...", "no heartbeat ..."), or ""."""
        return [""] * self.count

    def health(self) -> dict[str, object]:
        """Counters and rates for the health endpoint (link statistics, mocap rates); default: none."""
        return {}

    def close(self) -> None:  # noqa: B027 - nothing to release for in-process backends
        """Release links and threads."""


class Fleet:
    """Several backends seen as one fleet of N agents, in the order the backends are given."""

    def __init__(self, backends: Sequence[AgentBackend]) -> None:
        if not backends:
            raise ValueError("a fleet needs at least one backend")
        self.backends = tuple(backends)
        bounds = np.cumsum([0, *(b.count for b in self.backends)])
        self._slices = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]

    @property
    def count(self) -> int:
        return self._slices[-1].stop

    def telemetry(self) -> Telemetry:
        parts = [b.telemetry() for b in self.backends]
        if len(parts) == 1:
            return parts[0]
        states = [p.state for p in parts]
        return Telemetry(
            state=QuadState(
                position=np.concatenate([s.position for s in states]),
                velocity=np.concatenate([s.velocity for s in states]),
                quaternion=np.concatenate([s.quaternion for s in states]),
                body_rates=np.concatenate([s.body_rates for s in states]),
                rotor_speeds=np.concatenate([s.rotor_speeds for s in states]),
            ),
            on_ground=np.concatenate([p.on_ground for p in parts]),
            link_ok=np.concatenate([p.link_ok for p in parts]),
            motors_off=np.concatenate([p.motors_off for p in parts]),
            motors_off_at_s=np.concatenate([p.motors_off_at_s for p in parts]),
            autopilot=None
            if all(p.autopilot is None for p in parts)
            else np.concatenate([p.autopilot_modes() for p in parts]),
        )

    def send_setpoints(self, attitude: AttitudeTarget, reference: TrajectorySample, mode: np.ndarray) -> None:
        for backend, rows in zip(self.backends, self._slices, strict=True):
            backend.send_setpoints(attitude.rows(rows), reference.rows(rows), mode[rows])

    def arm(self, mask: np.ndarray) -> None:
        self._each("arm", mask)

    def disarm(self, mask: np.ndarray) -> None:
        self._each("disarm", mask)

    def motors_off(self, mask: np.ndarray, at_s: float) -> None:
        for backend, rows in zip(self.backends, self._slices, strict=True):
            if mask[rows].any():
                backend.motors_off(mask[rows], at_s)

    def advance(self, steps: int) -> None:
        for backend in self.backends:
            backend.advance(steps)

    def holding(self) -> np.ndarray:
        return np.concatenate([b.holding() for b in self.backends])

    def status_reasons(self) -> list[str]:
        return [reason for b in self.backends for reason in b.status_reasons()]

    def health(self) -> dict[str, object]:
        """Health of the backends that report any, by backend name."""
        return {b.name: h for b in self.backends if (h := b.health())}

    def close(self) -> None:
        for backend in self.backends:
            backend.close()

    def _each(self, method: str, mask: np.ndarray) -> None:
        for backend, rows in zip(self.backends, self._slices, strict=True):
            if mask[rows].any():
                getattr(backend, method)(mask[rows])
