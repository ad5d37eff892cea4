"""`SessionTap`: records a running station into a `SessionRecorder` without slowing its loops.

The station calls the tap after every physics batch and control tick (`Station.taps`), and
the command dispatcher after every operator command (`CommandDispatcher.listeners`). The
tap only copies arrays and compares flags on the loop thread; encoding, compression and
disk writes happen in one writer thread fed by a bounded queue. When the queue is full
(a disk too slow) messages are dropped and counted; when a write fails (disk full) the
writer stops and `health()` reports the error: the control loop never blocks or raises.
"""

from __future__ import annotations

import datetime
import functools
import logging
import math
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from gcs.agents.state_machine import FlightState
from gcs.config_files import resolve_config
from gcs.recording.recorder import SessionRecorder, scene_entities
from gcs.types import AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import load_vehicle
from gcs.virtual_world.world_file import WORLD_CONFIG_KIND

if TYPE_CHECKING:
    from gcs.runtime.commands import CommandDispatcher, CommandResult, OperatorCommand
    from gcs.runtime.settings import ServerSettings
    from gcs.runtime.station import Station

logger = logging.getLogger(__name__)

DEFAULT_STATE_RATE_HZ = 100.0
"""Agent states are recorded at most this often [Hz] (the physics rate decimated)."""
QUEUE_LIMIT_MESSAGES = 20_000
"""Writer backlog [messages] (~ 40 s at 100 Hz states + 50 Hz references and setpoints) before dropping."""
_STOP = object()
_LABELS = tuple(state.label for state in FlightState)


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
    """An `OperatorCommand` as JSON data (the inverse is `gcs.runtime.rerun.command_from_payload`)."""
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


def _copy_state(state: QuadState) -> QuadState:
    return QuadState(
        state.position.copy(), state.velocity.copy(), state.quaternion.copy(), state.body_rates.copy(),
        state.rotor_speeds,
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
        self.dropped = 0
        self.error = ""
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_limit)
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
    def _put(self, method: Callable[..., None], *args: Any) -> None:
        if self.error:
            return
        try:
            self._queue.put_nowait((method, args))
        except queue.Full:
            self.dropped += 1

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
        # On a fixed grid of station time, so a batch that overshoots one instant does not shift the rest.
        self._next_state_s = (math.floor(t / self.state_period_s + 1e-6) + 1) * self.state_period_s - 1e-9
        labels = [_LABELS[int(s)] for s in station.flight.states]
        self._put(self.recorder.record_states, t, self._ids, labels, _copy_state(station.fleet.telemetry().state))

    def after_control(self, station: Station, time_s: float) -> None:
        """References, setpoints and the events of this control tick."""
        reference = station.reference
        self._put(self.recorder.record_references, time_s, self._ids, TrajectorySample(
            reference.position.copy(), reference.velocity.copy(), reference.acceleration.copy(),
            np.asarray(reference.yaw, dtype=float).copy(),
        ))
        attitude = station.attitude
        if attitude is not None:
            self._put(self.recorder.record_setpoints, time_s, self._ids, AttitudeTarget(
                thrust=attitude.thrust.copy(), quaternion=attitude.quaternion.copy(), body_rates=attitude.body_rates,
                acceleration=attitude.acceleration.copy(), torque=attitude.torque,
            ))
        self._events(station, time_s)

    def _events(self, station: Station, time_s: float) -> None:
        flight = station.flight.states
        if self._flight is not None and not np.array_equal(flight, self._flight):
            changed = np.flatnonzero(flight != self._flight)
            self._put(self.recorder.record_event, time_s, "transition", {
                "agents": [self._ids[i] for i in changed],
                "from": [_LABELS[int(self._flight[i])] for i in changed],
                "to": [_LABELS[int(flight[i])] for i in changed],
            })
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
        if before is not None and not np.array_equal(flags, before):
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
            "backlog": self._queue.qsize(),
        }

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, then the footer (idempotent)."""
        if not self._thread.is_alive():
            return
        while True:
            try:
                self._queue.put(_STOP, timeout=0.1)
                break
            except queue.Full:
                if not self._thread.is_alive():
                    return
        self._thread.join(timeout_s)

    # -- writer thread -----------------------------------------------------------------------
    def _run(self) -> None:
        recorder = self.recorder
        while True:
            try:
                item = self._queue.get(timeout=recorder.flush_interval_s)
            except queue.Empty:
                item = None
            try:
                if item is _STOP:
                    recorder.close()
                    return
                if item is None:
                    recorder.flush()  # nothing arrived for a second: still flush what is open
                    continue
                method, args = item
                method(*args)
            except Exception as error:  # disk full, permissions: report, stop writing, keep the loop alive
                self.error = f"{type(error).__name__}: {error}"
                logger.error("recording %s failed: %s", self.path, self.error)
                self._drain()
                return

    def _drain(self) -> None:
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                return


def start_recording(settings: ServerSettings, station: Station, dispatcher: CommandDispatcher) -> SessionTap:
    """Open the session file of `settings.recording`, record the start, and hook the tap into the loops."""
    config = settings.recording
    path = Path(config.path) if config.path else session_path(config.folder)
    recorder = SessionRecorder(path, flush_interval_s=config.flush_interval_s)
    tap = SessionTap(recorder, state_rate_hz=config.state_rate_hz)
    tap.start(station, settings.model_dump(mode="json"))
    steps = round(1.0 / (config.state_rate_hz * station.physics_dt))
    station.tap_every_steps = max(1, steps)
    station.taps.append(tap)
    dispatcher.listeners.append(tap)
    return tap
