"""`MavlinkLink`: vehicles over one or more MAVLink connections, keyed by system id.

Threads: one reader per connection (`Connection`) ingests telemetry; one scheduler thread
(`RealTimeLoop`) streams setpoints at `setpoint_rate_hz` on absolute deadlines, sends the GCS
heartbeat at 1 Hz, checks link health, re-sends commands and steps the offboard sequences
(`OffboardSequence`). Everything crossing threads is guarded by one lock; events
(`LinkEvent`) go to subscribers, whose callbacks run in link threads and must be quick. Every
time the link reads comes from its one injected clock, which must advance with real time (the
link's timeouts are measured on it).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from pydantic import Field

from gcs.geometry import yaw_from_quat
from gcs.mavlink_link.commands import (
    DEFAULT_RETRIES,
    DEFAULT_RETRY_INTERVAL_S,
    CommandResult,
    CommandTracker,
)
from gcs.mavlink_link.connection import Connection
from gcs.mavlink_link.events import LinkEvent, LinkEventKind
from gcs.mavlink_link.offboard import OffboardSequence
from gcs.mavlink_link.protocol import (
    AUTOPILOT_COMPONENT_ID,
    FORCE_DISARM_MAGIC,
    MAV,
    OFFBOARD,
    Px4Mode,
)
from gcs.mavlink_link.scheduler import RealTimeLoop
from gcs.mavlink_link.setpoints import attitude_target, mocap_odometry, position_target, vision_position_estimate
from gcs.mavlink_link.telemetry import VehicleSnapshot, VehicleTelemetry
from gcs.vehicle import StrictModel

log = logging.getLogger(__name__)

GCS_HEARTBEAT_PERIOD_S = 1.0
WAIT_POLL_S = 0.02
"""How often `wait_for_vehicles` looks [s]."""


class LinkConfig(StrictModel):
    """Settings of a MAVLink link (pydantic, from config files)."""

    connections: list[str] = Field(default_factory=list)
    """URLs: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, serial:DEV:BAUD."""
    heartbeat_timeout_s: float = Field(default=2.0, gt=0.0)
    """No HEARTBEAT for this long -> link_lost [s]."""
    setpoint_rate_hz: float = Field(default=50.0, ge=20.0, le=500.0)
    """Offboard setpoint stream rate [Hz]; PX4 needs > 2 Hz, we keep >= 20 Hz."""
    offboard_warmup_s: float = Field(default=0.5, ge=0.0)
    """Setpoints streamed before OFFBOARD is requested [s]."""
    offboard_attempts: int = Field(default=5, ge=1)
    """OFFBOARD requests (each with the command retries below) before the sequence gives up."""
    offboard_retry_interval_s: float = Field(default=1.0, ge=0.0)
    """Pause after a refused or unanswered OFFBOARD request before the next one [s]."""
    command_retry_interval_s: float = Field(default=DEFAULT_RETRY_INTERVAL_S, gt=0.0)
    command_retries: int = Field(default=DEFAULT_RETRIES, ge=0)
    estop_level: Literal["kill", "terminate"] = "kill"
    """E-stop: `kill` = force-disarm (COMPONENT_ARM_DISARM p2 = 21196), `terminate` = DO_FLIGHTTERMINATION."""
    mocap_message: Literal["vision_position_estimate", "odometry"] = "vision_position_estimate"
    signing_key_hex: str | None = None
    """64 hex digits: MAVLink 2 signing secret (None: unsigned)."""
    realtime_priority: bool = False
    """Run the setpoint scheduler thread with SCHED_FIFO (Linux, needs CAP_SYS_NICE); ignored if refused."""


@dataclass(slots=True)
class _Vehicle:
    telemetry: VehicleTelemetry
    connection: Connection
    setpoint: MAV.MAVLink_message | None = None
    streaming: bool = False
    offboard_wanted: bool = False
    """We asked for OFFBOARD: the vehicle leaving it on its own is a failsafe (offboard_lost)."""
    offboard: OffboardSequence | None = None
    """The latest offboard sequence (cancelled by a new one, another mode, an e-stop or the end of the stream)."""


class MavlinkLink:
    """Vehicles over MAVLink (see module doc).

    Args:
        config: link settings.
        clock: monotonic time [s] (injected for tests); the link reads no other.
    """

    def __init__(self, config: LinkConfig | None = None, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config or LinkConfig()
        self._clock = clock
        self._start_s = clock()
        self._lock = threading.RLock()
        self._vehicles: dict[int, _Vehicle] = {}
        self._connections: list[Connection] = []
        self._subscribers: list[Callable[[LinkEvent], None]] = []
        self._offboard_sequences: list[OffboardSequence] = []
        self._commands = CommandTracker(self._send_to, clock)
        self._signing_key = bytes.fromhex(self.config.signing_key_hex) if self.config.signing_key_hex else None
        self._scheduler = RealTimeLoop(
            self._tick,
            1.0 / self.config.setpoint_rate_hz,
            name="mavlink-scheduler",
            realtime_priority=self.config.realtime_priority,
        )
        self._heartbeat = MAV.MAVLink_heartbeat_message(
            MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, MAV.MAV_STATE_ACTIVE, 3
        )
        self._next_heartbeat_s = -math.inf
        self.send_times_s: dict[int, list[float]] = {}
        """Per vehicle, the send times of setpoints when `record_send_times` is on (benchmarks)."""
        self.record_send_times = False
        for url in self.config.connections:
            self.add_connection(url)

    # ----- lifecycle -----
    def add_connection(self, url: str) -> Connection:
        connection = Connection(url, self._on_message, signing_key=self._signing_key)
        with self._lock:
            self._connections.append(connection)
        if self._scheduler.running:
            connection.start()
        return connection

    @property
    def connections(self) -> list[Connection]:
        return list(self._connections)

    def start(self) -> None:
        """Start the reader threads and the scheduler."""
        for connection in self._connections:
            connection.start()
        self._scheduler.start()

    def close(self) -> None:
        self._scheduler.close()
        for connection in self._connections:
            connection.close()

    def __enter__(self) -> MavlinkLink:
        self.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # ----- events -----
    def subscribe(self, callback: Callable[[LinkEvent], None]) -> None:
        """Call `callback(event)` for every event (in a link thread)."""
        self._subscribers.append(callback)

    def _publish(self, event: LinkEvent) -> None:
        for callback in list(self._subscribers):
            try:
                callback(event)
            except Exception:
                log.exception("link event subscriber failed on %s", event)

    # ----- telemetry -----
    def system_ids(self) -> list[int]:
        with self._lock:
            return sorted(self._vehicles)

    def snapshot(self, system_id: int) -> VehicleSnapshot | None:
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            return None if vehicle is None else vehicle.telemetry.snapshot(self._clock())

    def snapshots(self) -> dict[int, VehicleSnapshot]:
        now = self._clock()
        with self._lock:
            return {sid: v.telemetry.snapshot(now) for sid, v in self._vehicles.items()}

    def wait_for_vehicles(self, system_ids: Iterable[int], timeout_s: float) -> bool:
        """Block until every vehicle in `system_ids` has a live link (or `timeout_s` [s] passes)."""
        wanted = set(system_ids)
        deadline = self._clock() + timeout_s
        while self._clock() < deadline:
            snapshots = self.snapshots()
            if all(sid in snapshots and snapshots[sid].link_ok for sid in wanted):
                return True
            time.sleep(WAIT_POLL_S)
        return False

    def garbage_counts(self) -> dict[str, int]:
        """Bad frames, bad bytes, truncated frames and unknown messages summed over connections."""
        totals = {"bad_frames": 0, "bad_bytes": 0, "truncated_frames": 0, "unknown_messages": 0, "messages": 0}
        for connection in self._connections:
            for key in totals:
                totals[key] += getattr(connection.stats, key)
        return totals

    def _on_message(self, message: MAV.MAVLink_message, connection: Connection) -> None:
        name = message.get_type()
        if message.get_srcComponent() != AUTOPILOT_COMPONENT_ID:
            return
        if name == "HEARTBEAT" and message.autopilot == MAV.MAV_AUTOPILOT_INVALID:
            return  # another ground station
        now = self._clock()
        with self._lock:
            events = self._ingest(message, connection, now)
        if events is None:
            return
        if name == "COMMAND_ACK":
            self._commands.on_ack(message.get_srcSystem(), message)
        for event in events:
            self._publish(event)

    def _ingest(self, message: MAV.MAVLink_message, connection: Connection, now: float) -> list[LinkEvent] | None:
        """Apply one vehicle message (under the lock): the events it causes, None from an unknown vehicle."""
        system_id = message.get_srcSystem()
        name = message.get_type()
        events: list[LinkEvent] = []
        vehicle = self._vehicles.get(system_id)
        if vehicle is None:
            if name != "HEARTBEAT":
                return None
            vehicle = _Vehicle(VehicleTelemetry(system_id), connection)
            self._vehicles[system_id] = vehicle
            events.append(LinkEvent(LinkEventKind.VEHICLE_DISCOVERED, system_id, now, url=connection.url))
        vehicle.connection = connection
        if name == "HEARTBEAT":
            events += self._heartbeat_events(vehicle, message, now, discovered=bool(events))
        elif name != "COMMAND_ACK":
            vehicle.telemetry.apply(message, now)
            if name == "STATUSTEXT":
                text = vehicle.telemetry.status_texts[-1][1]
                events.append(LinkEvent(LinkEventKind.STATUSTEXT, system_id, now, text=text))
        return events

    @staticmethod
    def _heartbeat_events(
        vehicle: _Vehicle, message: MAV.MAVLink_message, now: float, *, discovered: bool
    ) -> list[LinkEvent]:
        """Apply a HEARTBEAT: link recovery, arming and mode changes, and a failsafe's exit from OFFBOARD."""
        telemetry = vehicle.telemetry
        system_id = telemetry.system_id
        events: list[LinkEvent] = []
        was_armed, old_mode = telemetry.armed, telemetry.mode
        if not telemetry.link_ok and not discovered:
            events.append(LinkEvent(LinkEventKind.LINK_RECOVERED, system_id, now))
        telemetry.link_ok = True
        telemetry.apply(message, now)
        if telemetry.armed != was_armed:
            events.append(LinkEvent(LinkEventKind.ARMED if telemetry.armed else LinkEventKind.DISARMED, system_id, now))
        if telemetry.mode != old_mode:
            changed = LinkEvent(
                LinkEventKind.MODE_CHANGED, system_id, now, mode=telemetry.mode, custom_mode=telemetry.custom_mode
            )
            events.append(changed)
            if vehicle.offboard_wanted and old_mode == OFFBOARD:
                vehicle.offboard_wanted = False
                text = telemetry.status_texts[-1][1] if telemetry.status_texts else ""
                events.append(replace(changed, kind=LinkEventKind.OFFBOARD_LOST, text=text))
        return events

    # ----- commands -----
    def command(self, system_id: int, command: int, params: Iterable[float] = ()) -> Future[CommandResult]:
        """Send MAV_CMD `command` to `system_id` with ACK tracking and the configured retries."""
        return self._commands.submit(
            system_id,
            command,
            tuple(params),
            retry_interval_s=self.config.command_retry_interval_s,
            retries=self.config.command_retries,
        )

    def arm(self, system_id: int) -> Future[CommandResult]:
        return self.command(system_id, MAV.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))

    def disarm(self, system_id: int) -> Future[CommandResult]:
        return self.command(system_id, MAV.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))

    def force_disarm(self, system_id: int) -> Future[CommandResult]:
        """Motors off now, even in flight (PX4 kill)."""
        return self.command(system_id, MAV.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, float(FORCE_DISARM_MAGIC)))

    def terminate(self, system_id: int) -> Future[CommandResult]:
        return self.command(system_id, MAV.MAV_CMD_DO_FLIGHTTERMINATION, (1.0,))

    def estop(self, system_id: int) -> Future[CommandResult]:
        """Emergency stop at the configured level; the setpoint stream stops too."""
        self.stop_setpoint_stream(system_id)
        self._cancel_offboard(system_id, still_wanted=False)
        return self.terminate(system_id) if self.config.estop_level == "terminate" else self.force_disarm(system_id)

    def set_mode(self, system_id: int, mode: Px4Mode) -> Future[CommandResult]:
        """DO_SET_MODE with PX4 custom main/sub mode (any mode but OFFBOARD cancels the offboard sequence)."""
        if mode != OFFBOARD:
            self._cancel_offboard(system_id, still_wanted=False)
        params = (float(MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(mode.main), float(mode.sub))
        return self.command(system_id, MAV.MAV_CMD_DO_SET_MODE, params)

    def start_offboard(self, system_id: int) -> Future[CommandResult]:
        """The offboard sequence: stream setpoints (a hold at the current position if none was set),
        wait `offboard_warmup_s`, then switch to OFFBOARD; keep streaming afterwards.

        A refused or unanswered switch (each request has the command retries) is requested again
        after `offboard_retry_interval_s`, up to `offboard_attempts` requests, with an
        `offboard_retry` event each time and `offboard_failed` after the last. The future
        resolves with the last request's result (SUPERSEDED when a later sequence, another
        mode, an e-stop or the end of the stream cancelled it).
        """
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is None:
                raise ValueError(f"no vehicle with system id {system_id}")
            if vehicle.setpoint is None:
                vehicle.setpoint = _hold_here(vehicle.telemetry)
            vehicle.streaming = True
            self._cancel_offboard(system_id, still_wanted=True)
            sequence = OffboardSequence(
                system_id,
                self._clock(),
                warmup_s=self.config.offboard_warmup_s,
                requests=self.config.offboard_attempts,
                retry_interval_s=self.config.offboard_retry_interval_s,
                lock=self._lock,
                vehicle=vehicle,
                send_request=lambda: self.set_mode(system_id, OFFBOARD),
                publish=self._publish,
            )
            vehicle.offboard = sequence
            self._offboard_sequences.append(sequence)
        return sequence.result

    def _cancel_offboard(self, system_id: int, *, still_wanted: bool) -> None:
        """Cancel the vehicle's offboard sequence; unless `still_wanted`, its leaving OFFBOARD is no failsafe."""
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is None:
                return
            if vehicle.offboard is not None:
                vehicle.offboard.cancel()
            if not still_wanted:
                vehicle.offboard_wanted = False

    # ----- setpoints -----
    def set_position_target(
        self,
        system_id: int,
        position_m: np.ndarray,
        velocity_m_s: np.ndarray,
        acceleration_m_s2: np.ndarray,
        yaw_rad: float,
        *,
        stream: bool = True,
    ) -> None:
        """Latest position reference [ENU] for `system_id`, streamed at the setpoint rate."""
        message = position_target(0, system_id, position_m, velocity_m_s, acceleration_m_s2, yaw_rad)
        self._set_setpoint(system_id, message, stream)

    def set_attitude_target(
        self,
        system_id: int,
        quaternion: np.ndarray,
        thrust_normalised: float,
        body_rates_rad_s: np.ndarray | None = None,
        *,
        stream: bool = True,
    ) -> None:
        """Latest attitude (wxyz FLU->ENU) + normalised thrust [0, 1] for `system_id`, streamed."""
        message = attitude_target(0, system_id, quaternion, thrust_normalised, body_rates_rad_s)
        self._set_setpoint(system_id, message, stream)

    def stop_setpoint_stream(self, system_id: int) -> None:
        """Stop streaming to `system_id`; a vehicle still in OFFBOARD then engages its failsafe (offboard_lost)."""
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is not None:
                vehicle.streaming = False
                self._cancel_offboard(system_id, still_wanted=True)  # no OFFBOARD request without a stream

    def send_mocap(self, system_id: int, position_m: np.ndarray, quaternion: np.ndarray, time_usec: int) -> bool:
        """Forward a mocap pose [m; ENU], wxyz FLU->ENU, to that vehicle only (VISION_POSITION_ESTIMATE
        or ODOMETRY as configured)."""
        if self.config.mocap_message == "odometry":
            message: MAV.MAVLink_message = mocap_odometry(time_usec, position_m, quaternion)
        else:
            message = vision_position_estimate(time_usec, position_m, quaternion)
        return self._send_to(system_id, message)

    def _set_setpoint(self, system_id: int, message: MAV.MAVLink_message, stream: bool) -> None:
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is None:
                raise ValueError(f"no vehicle with system id {system_id}")
            vehicle.setpoint = message
            vehicle.streaming = vehicle.streaming or stream

    def _send_to(self, system_id: int, message: MAV.MAVLink_message) -> bool:
        with self._lock:
            vehicle = self._vehicles.get(system_id)
        if vehicle is None:
            return False
        return vehicle.connection.send(message, system_id)

    # ----- the scheduler's period -----
    def _tick(self) -> None:
        now = self._clock()
        self._stream_setpoints(now)
        if now >= self._next_heartbeat_s:
            self._next_heartbeat_s = now + GCS_HEARTBEAT_PERIOD_S
            for connection in self._connections:
                connection.send(self._heartbeat, None)
        self._check_health(now)
        self._commands.poll()
        self._step_offboard_sequences()

    def _stream_setpoints(self, now: float) -> None:
        boot_ms = int((now - self._start_s) * 1000.0)
        with self._lock:
            due = [(sid, v) for sid, v in self._vehicles.items() if v.streaming and v.setpoint is not None]
        for system_id, vehicle in due:
            message = vehicle.setpoint
            assert message is not None
            message.time_boot_ms = boot_ms & 0xFFFFFFFF
            if vehicle.connection.send(message, system_id) and self.record_send_times:
                self.send_times_s.setdefault(system_id, []).append(now)

    def _check_health(self, now: float) -> None:
        lost: list[int] = []
        with self._lock:
            for system_id, vehicle in self._vehicles.items():
                telemetry = vehicle.telemetry
                if telemetry.link_ok and now - telemetry.heartbeat_time_s > self.config.heartbeat_timeout_s:
                    telemetry.link_ok = False
                    lost.append(system_id)
        timeout_s = self.config.heartbeat_timeout_s
        for system_id in lost:
            self._publish(LinkEvent(LinkEventKind.LINK_LOST, system_id, now, heartbeat_timeout_s=timeout_s))

    def _step_offboard_sequences(self) -> None:
        with self._lock:
            sequences = list(self._offboard_sequences)
        now = self._clock()
        for sequence in sequences:
            sequence.step(now)
        with self._lock:
            self._offboard_sequences = [s for s in self._offboard_sequences if not s.done]


def _hold_here(telemetry: VehicleTelemetry) -> MAV.MAVLink_message:
    """A position target that holds the vehicle where it is (the warm-up stream when no setpoint was set)."""
    yaw = float(yaw_from_quat(telemetry.quaternion))
    return position_target(0, telemetry.system_id, telemetry.position_m, np.zeros(3), np.full(3, np.nan), yaw)
