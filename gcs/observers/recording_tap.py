"""`SessionTap`: records a running station into a `SessionRecorder` without slowing its loops.

The station calls the tap after every physics batch and control tick (`Station.taps`), and
the command dispatcher after every operator command (`CommandDispatcher.listeners`). On the
loop thread the tap only copies arrays and compares flags, and appends them to a deque (no
lock, no wake-up of another thread per message). One writer thread wakes every
`WRITE_PERIOD_S`, encodes and writes everything pending, and closes the chunk every half
`flush_interval_s`, so a crash loses at most about half the flush interval plus one write
period (0.35 s in `gcs up`, within the 1 s the design allows). When the backlog is full (a
disk too slow) messages are dropped and counted; when a write fails (disk full) the writer
stops and `health()` reports the error: the control loop never blocks or raises.
"""

from __future__ import annotations

import datetime
import functools
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import yaml
from pydantic import Field

from gcs.agents.state_machine import FlightState
from gcs.config_files import resolve_config
from gcs.recording import schemas
from gcs.recording.recorder import SessionRecorder, scene_entities
from gcs.vehicle import StrictModel, load_vehicle
from gcs.virtual_world.world_file import WORLD_CONFIG_KIND

if TYPE_CHECKING:
    from gcs.agents.backend import Fleet
    from gcs.station.commands import CommandDispatcher, CommandResult, OperatorCommand
    from gcs.station.station import Station

logger = logging.getLogger(__name__)

DEFAULT_STATE_RATE_HZ = 100.0
"""Agent states are recorded at most this often [Hz] (the physics rate decimated)."""
WRITE_PERIOD_S = 0.1
"""The writer thread wakes this often [s] and writes what is pending: about one binary message per channel
(10 state samples), short batches (~1.5 ms of work for 100 agents), so it never holds the GIL long against
the control loop, and few wake-ups and calls (not one per message or sample)."""
QUEUE_LIMIT_MESSAGES = 20_000
"""Writer backlog [messages] (~ 40 s at 100 Hz states + 50 Hz references and setpoints) before dropping."""
_LABELS = np.array([state.label for state in FlightState], dtype=object)
_SAMPLE_FIELDS = {topic: schemas.sample_fields(topic) for topic in schemas.BINARY}
"""The arrays of one sample of each binary channel, in the order the loop thread hands them over (schema order)."""


def session_path(folder: str | Path, now: datetime.datetime | None = None) -> Path:
    """A new file `<folder>/<UTC timestamp>.mcap` that does not exist yet (suffixed -1, -2 ... if it does)."""
    now = now or datetime.datetime.now(datetime.UTC)
    stem = now.strftime("%Y-%m-%dT%H-%M-%SZ")
    folder = Path(folder)
    path, serial = folder / f"{stem}.mcap", 0
    while path.exists():
        serial += 1
        path = folder / f"{stem}-{serial}.mcap"
    return path


def world_content(world_name: str) -> dict[str, Any]:
    """The world file as data (`name` + the parsed YAML), so a replay rebuilds the same world."""
    try:
        path = resolve_config(WORLD_CONFIG_KIND, world_name)
        return {"name": world_name, "path": str(path), "file": yaml.safe_load(path.read_text())}
    except Exception as error:  # a missing file must not stop the server from recording
        return {"name": world_name, "error": str(error)}


def command_payload(command: OperatorCommand) -> dict[str, Any]:
    """An `OperatorCommand` as JSON data (the inverse is `gcs.app.rerun.command_from_payload`)."""
    return {
        "command": command.command.label,
        "agent_ids": None if command.agent_ids is None else list(command.agent_ids),
        "goal_m": None if command.goal_m is None else list(command.goal_m),
        "spacing_m": command.spacing_m,
    }


def result_payload(result: CommandResult) -> dict[str, Any]:
    return {
        "error": result.error,
        "message": result.message,
        "outcomes": [
            {"id": o.agent_id, "accepted": o.accepted, "state": o.state, "reason": o.reason, "goal_m": o.goal_m}
            for o in result.outcomes
        ],
    }


@functools.cache
def _mass_kg(vehicle: str) -> float:
    try:
        return float(load_vehicle(vehicle).mass_kg)
    except Exception:  # a vehicle without a config file (a physical drone known only by name)
        return float("nan")


def _state_copies(fleet: Fleet) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, quaternion and body rates (N, ...) of the whole fleet, as fresh arrays.

    From each backend's `state()`: `Fleet.telemetry` would also gather the flags and rotor speeds
    the recording does not use (a simulated backend computes them on every call), and then still need a copy.
    """
    states = [backend.state() for backend in fleet.backends]
    if len(states) == 1:
        s = states[0]
        return s.position.copy(), s.velocity.copy(), s.quaternion.copy(), s.body_rates.copy()
    return (
        np.concatenate([s.position for s in states]),
        np.concatenate([s.velocity for s in states]),
        np.concatenate([s.quaternion for s in states]),
        np.concatenate([s.body_rates for s in states]),
    )


class SessionTap:
    """Feeds a station's states, references, setpoints, commands and events to a recorder.

    Args:
        recorder: the open recorder (the tap's writer thread becomes its only user).
        state_rate_hz: highest agent-state rate [Hz].
        queue_limit: writer backlog [messages] before dropping.
    """

    def __init__(
        self, recorder: SessionRecorder, *, state_rate_hz: float = DEFAULT_STATE_RATE_HZ,
        queue_limit: int = QUEUE_LIMIT_MESSAGES,
    ) -> None:
        if state_rate_hz <= 0:
            raise ValueError(f"state_rate_hz must be positive, got {state_rate_hz}")
        self.recorder = recorder
        self.path = recorder.path
        self.state_period_s = 1.0 / state_rate_hz
        self.flush_period_s = recorder.flush_interval_s / 2
        """The writer closes the chunk this often [s]: a crash loses about this plus one `WRITE_PERIOD_S`."""
        self.dropped = 0
        self.error = ""
        self.loop_cpu_s = 0.0
        """CPU time the tap spent on the station's loop thread [s] (copies, comparisons)."""
        self.writer_cpu_s = 0.0
        """CPU time of the writer thread [s] (encoding, compression, writes)."""
        self._pending: deque[tuple[Callable[..., None], tuple[Any, ...]]] = deque()
        self._samples: dict[str, deque[tuple[Any, ...]]] = {topic: deque() for topic in _SAMPLE_FIELDS}
        """Per binary channel: (time, arrays in `_SAMPLE_FIELDS` order) of each sample, written as one batch."""
        self._queue_limit = queue_limit
        self._stop = threading.Event()
        self._next_state_s = 0.0
        self._ids: list[str] = []
        self._flight: np.ndarray | None = None
        self._link: np.ndarray | None = None
        self._colliding: np.ndarray | None = None
        self._event_serial = 0
        self._station: Station | None = None
        self._thread = threading.Thread(target=self._run, name="gcs-recorder", daemon=True)
        self._thread.start()

    # -- loop thread -------------------------------------------------------------------------
    def _backlog(self) -> int:
        return len(self._pending) + sum(len(queue) for queue in self._samples.values())

    def _room(self) -> bool:
        """Whether to take one more message: not after a write error; counted as dropped when the backlog is full."""
        if self.error:
            return False
        if self._backlog() >= self._queue_limit:
            self.dropped += 1
            return False
        return True

    def _put(self, method: Callable[..., None], *args: Any) -> None:
        # deque.append is atomic: callers on other threads (commands) need no lock either.
        if self._room():
            self._pending.append((method, args))

    def _put_sample(self, topic: str, *values: Any) -> None:
        """One sample of a binary channel: its time and fresh arrays in `_SAMPLE_FIELDS[topic]` order."""
        if self._room():
            self._samples[topic].append(values)

    def start(self, station: Station, config: dict[str, Any]) -> None:
        """Record the config, the world and who the agents are (call once, before the loops run)."""
        self._station = station
        t = station.time_s
        registry = station.registry
        self._ids = [str(i) for i in registry.ids]
        self._put(self.recorder.record_config, t, config)
        self._put(self.recorder.record_world, t, world_content(str(config.get("world", station.world.name))),
                  scene_entities(station.world))
        vehicles = [a.vehicle for a in registry.agents]
        self._put(
            self.recorder.record_agents, t, self._ids, [a.kind for a in registry.agents], vehicles,
            np.array([_mass_kg(name) for name in vehicles]), registry.radius_m.copy(),
        )
        self._event_serial = station.event_serial
        self.after_physics(station)

    def after_physics(self, station: Station) -> None:
        """States at most every `state_period_s` of station time (stamped with the exact station time)."""
        t = station.time_s
        if t + 1e-9 < self._next_state_s:
            return
        started = time.thread_time()
        # On a fixed grid of station time, so a batch that overshoots one instant does not shift the rest.
        self._next_state_s = (math.floor(t / self.state_period_s + 1e-6) + 1) * self.state_period_s - 1e-9
        self._put_sample(schemas.STATES, t, station.flight.states.copy(), *_state_copies(station.fleet))
        self.loop_cpu_s += time.thread_time() - started

    def after_control(self, station: Station, time_s: float) -> None:
        """References, setpoints and the events of this control tick (plain array copies; built in the writer)."""
        started = time.thread_time()
        r = station.reference
        self._put_sample(schemas.REFERENCES, time_s, r.position.copy(), r.velocity.copy(), r.acceleration.copy(),
                         np.array(r.yaw, dtype=float))
        a = station.attitude
        if a is not None:
            self._put_sample(schemas.SETPOINTS, time_s, a.thrust.copy(), a.quaternion.copy(), a.acceleration.copy())
        self._events(station, time_s)
        self.loop_cpu_s += time.thread_time() - started

    def _events(self, station: Station, time_s: float) -> None:
        flight = station.flight.states
        before = self._flight
        if before is not None and flight.tobytes() != before.tobytes():
            self._put(self._write_transition, time_s, before, flight.copy())
        self._flight = flight.copy()
        self._link = self._edges(time_s, station.telemetry.link_ok, self._link, "link_restored", "link_lost")
        colliding = station.collisions.colliding
        self._colliding = self._edges(time_s, colliding, self._colliding, "collision", "collision_end")
        new = station.event_serial - self._event_serial
        if new > 0:
            self._event_serial = station.event_serial
            for event in list(station.events)[-min(new, len(station.events)):]:
                payload = {"level": event.level, "text": event.text}
                self._put(self.recorder.record_event, event.time_s, "station", payload)

    def _edges(self, time_s: float, flags: np.ndarray, before: np.ndarray | None, rise: str, fall: str) -> np.ndarray:
        """Record which agents' flag went up (`rise`) or down (`fall`) since the last tick."""
        if before is not None and flags.tobytes() != before.tobytes():
            for kind, mask in ((rise, flags & ~before), (fall, ~flags & before)):
                if mask.any():
                    agents = [self._ids[i] for i in np.flatnonzero(mask)]
                    self._put(self.recorder.record_event, time_s, kind, {"agents": agents})
        return flags.copy()

    def command_done(self, command: OperatorCommand, result: CommandResult) -> None:
        """An operator command from any interface and its result, at the station time it ran."""
        t = self._station.time_s if self._station is not None else 0.0
        self._put(self.recorder.record_command, t, command.source, command_payload(command), result_payload(result))

    def selection_done(self, kind: str, name: str, error: str | None) -> None:
        """A planner or controller selection (`select_planner` / `select_controller`)."""
        t = self._station.time_s if self._station is not None else 0.0
        payload = {"command": f"select_{kind}", "name": name}
        self._put(self.recorder.record_command, t, "operator", payload, {"error": error, "message": error or name})

    def health(self) -> dict[str, Any]:
        """For the server's health report."""
        return {
            "path": str(self.path),
            "ok": not self.error,
            "error": self.error,
            "messages": self.recorder.message_count,
            "dropped": self.dropped,
            "backlog": self._backlog(),
            "loop_cpu_s": self.loop_cpu_s,
            "writer_cpu_s": self.writer_cpu_s,
        }

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is pending, then the footer (idempotent)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    # -- writer thread -----------------------------------------------------------------------
    def _write_samples(self, topic: str, queue: deque[tuple[Any, ...]]) -> None:
        """Everything pending on one binary channel as one call: a few samples stacked, not one call each."""
        samples = [queue.popleft() for _ in range(len(queue))]
        if not samples:
            return
        columns = list(zip(*samples, strict=True))
        fields = {name: np.stack(column) for name, column in zip(_SAMPLE_FIELDS[topic], columns[1:], strict=True)}
        self.recorder.record_samples(topic, np.array(columns[0], dtype=float), self._ids, fields)

    def _write_transition(self, t: float, before: np.ndarray, after: np.ndarray) -> None:
        changed = np.flatnonzero(after != before)
        self.recorder.record_event(t, "transition", {
            "agents": [self._ids[i] for i in changed],
            "from": _LABELS[before[changed]].tolist(),
            "to": _LABELS[after[changed]].tolist(),
        })

    def _run(self) -> None:
        recorder, pending = self.recorder, self._pending
        next_flush = time.monotonic() + self.flush_period_s
        while True:
            stopping = self._stop.wait(WRITE_PERIOD_S)
            started = time.thread_time()
            try:
                while pending:
                    method, args = pending.popleft()
                    method(*args)
                for topic, queue in self._samples.items():
                    self._write_samples(topic, queue)
                if stopping:
                    recorder.close()
                    return
                if time.monotonic() >= next_flush:
                    recorder.flush()
                    next_flush = time.monotonic() + self.flush_period_s
            except Exception as error:  # disk full, permissions: report, stop writing, keep the loop alive
                self.error = f"{type(error).__name__}: {error}"
                logger.error("recording %s failed: %s", self.path, self.error)
                pending.clear()
                for queue in self._samples.values():
                    queue.clear()
                return
            finally:
                self.writer_cpu_s += time.thread_time() - started


class RecordingConfig(StrictModel):
    """Session recording (gcs.recording): one MCAP file per `gcs up`, flushed at least every second."""

    enabled: bool = True
    folder: str = "sessions"
    """Folder of the session files `<UTC timestamp>.mcap` (relative to the working directory)."""
    path: str | None = None
    """An explicit file instead of a new one in `folder`."""
    state_rate_hz: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 100.0
    """Highest rate of the recorded agent states [Hz] (the physics rate decimated)."""
    flush_interval_s: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 0.5
    """Longest time between flushes [s]: about what a crash can lose (half the 1 s the design allows)."""


def start_recording(
    config: RecordingConfig, settings_json: dict[str, Any], station: Station, dispatcher: CommandDispatcher
) -> SessionTap:
    """Open the session file of `config`, record the start (with the server's settings), hook the tap into the loops."""
    path = Path(config.path) if config.path else session_path(config.folder)
    recorder = SessionRecorder(path, flush_interval_s=config.flush_interval_s)
    tap = SessionTap(recorder, state_rate_hz=config.state_rate_hz)
    tap.start(station, settings_json)
    steps = round(1.0 / (config.state_rate_hz * station.physics_dt))
    station.tap_every_steps = max(1, steps)
    station.taps.append(tap)
    dispatcher.listeners.append(tap)
    return tap
