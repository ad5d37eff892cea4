"""`MavlinkLink`: vehicles over one or more MAVLink connections, keyed by system id.

Threads: one reader per connection (`Connection`) ingests telemetry; one scheduler thread
streams setpoints at `setpoint_rate_hz` on absolute deadlines, sends the GCS heartbeat at
1 Hz, checks link health and re-sends commands. Everything crossing threads is guarded by
one lock; events go to subscribers (callbacks run in link threads and must be quick;
`asyncio_queue` hands them to an event loop with `call_soon_threadsafe`).
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from gcs.mavlink_link.commands import (
    DEFAULT_RETRIES,
    DEFAULT_RETRY_INTERVAL_S,
    RESULT_SUPERSEDED,
    CommandResult,
    CommandTracker,
)
from gcs.mavlink_link.connection import Connection
from gcs.mavlink_link.events import LinkEvent, LinkEventKind
from gcs.mavlink_link.protocol import (
    AUTOPILOT_COMPONENT_ID,
    FORCE_DISARM_MAGIC,
    MAV,
    OFFBOARD,
    Px4Mode,
)
from gcs.mavlink_link.setpoints import attitude_target, mocap_odometry, position_target, vision_position_estimate
from gcs.mavlink_link.telemetry import VehicleSnapshot, VehicleTelemetry
from gcs.vehicle import StrictModel

log = logging.getLogger(__name__)

GCS_HEARTBEAT_PERIOD_S = 1.0
_LATE_RESYNC_PERIODS = 5
"""A scheduler more than this many periods late restarts its deadlines instead of bursting."""
REALTIME_PRIORITY = 50
"""SCHED_FIFO priority of the scheduler thread when `realtime_priority` is on."""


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
    offboard_sequence: int = 0
    """Incremented by every new offboard sequence and every cancellation (stale attempts see it)."""
    sent_setpoints: int = 0


class MavlinkLink:
    """Vehicles over MAVLink (see module doc).

    Args:
        config: link settings.
        clock: monotonic time [s] (injected for tests).
    """

    def __init__(self, config: LinkConfig | None = None, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config or LinkConfig()
        self._clock = clock
        self._start_s = clock()
        self._lock = threading.RLock()
        self._vehicles: dict[int, _Vehicle] = {}
        self._connections: list[Connection] = []
        self._subscribers: list[Callable[[LinkEvent], None]] = []
        self._deferred: list[tuple[float, Callable[[], None]]] = []
        self._commands = CommandTracker(self._send_to, clock)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._signing_key = bytes.fromhex(self.config.signing_key_hex) if self.config.signing_key_hex else None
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
        if self._thread is not None:
            connection.start()
        return connection

    @property
    def connections(self) -> list[Connection]:
        return list(self._connections)

    def start(self) -> None:
        """Start the reader threads and the scheduler."""
        for connection in self._connections:
            connection.start()
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="mavlink-scheduler", daemon=True)
            self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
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

    def asyncio_queue(self, loop: asyncio.AbstractEventLoop) -> asyncio.Queue[LinkEvent]:
        """An asyncio queue on `loop` that receives every event."""
        queue: asyncio.Queue[LinkEvent] = asyncio.Queue()

        def forward(event: LinkEvent) -> None:
            loop.call_soon_threadsafe(queue.put_nowait, event)

        self.subscribe(forward)
        return queue

    def _emit(self, kind: LinkEventKind, system_id: int, **fields: Any) -> None:
        event = LinkEvent(kind, system_id, self._clock(), **fields)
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
        """Block until every vehicle in `system_ids` has a live link (or the timeout passes)."""
        wanted = set(system_ids)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            snapshots = self.snapshots()
            if all(sid in snapshots and snapshots[sid].link_ok for sid in wanted):
                return True
            time.sleep(0.02)
        return False

    def garbage_counts(self) -> dict[str, int]:
        """Bad frames, bad bytes, truncated frames and unknown messages summed over connections."""
        totals = {"bad_frames": 0, "bad_bytes": 0, "truncated_frames": 0, "unknown_messages": 0, "messages": 0}
        for connection in self._connections:
            for key in totals:
                totals[key] += getattr(connection.stats, key)
        return totals

    def _on_message(self, message: MAV.MAVLink_message, connection: Connection) -> None:
        system_id = message.get_srcSystem()
        name = message.get_type()
        if message.get_srcComponent() != AUTOPILOT_COMPONENT_ID:
            return
        if name == "HEARTBEAT" and message.autopilot == MAV.MAV_AUTOPILOT_INVALID:
            return  # another ground station
        now = self._clock()
        events: list[tuple[LinkEventKind, dict[str, Any]]] = []
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is None:
                if name != "HEARTBEAT":
                    return
                vehicle = _Vehicle(VehicleTelemetry(system_id), connection)
                self._vehicles[system_id] = vehicle
                events.append((LinkEventKind.VEHICLE_DISCOVERED, {"url": connection.url}))
            vehicle.connection = connection
            telemetry = vehicle.telemetry
            if name == "HEARTBEAT":
                was_armed, old_mode = telemetry.armed, telemetry.mode
                if not telemetry.link_ok and events == []:
                    events.append((LinkEventKind.LINK_RECOVERED, {}))
                telemetry.link_ok = True
                telemetry.apply(message, now)
                if telemetry.armed != was_armed:
                    events.append((LinkEventKind.ARMED if telemetry.armed else LinkEventKind.DISARMED, {}))
                if telemetry.mode != old_mode:
                    mode = {"mode": telemetry.mode, "custom_mode": telemetry.custom_mode}
                    events.append((LinkEventKind.MODE_CHANGED, mode))
                    if vehicle.offboard_wanted and old_mode == OFFBOARD:
                        vehicle.offboard_wanted = False
                        last_text = telemetry.status_texts[-1][1] if telemetry.status_texts else ""
                        events.append((LinkEventKind.OFFBOARD_LOST, {**mode, "text": last_text}))
            elif name == "COMMAND_ACK":
                pass
            else:
                telemetry.apply(message, now)
                if name == "STATUSTEXT":
                    events.append((LinkEventKind.STATUSTEXT, {"text": telemetry.status_texts[-1][1]}))
        if name == "COMMAND_ACK":
            self._commands.on_ack(system_id, message)
        for kind, fields in events:
            self._emit(kind, system_id, **fields)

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
        with self._lock:
            if system_id in self._vehicles:
                self._vehicles[system_id].offboard_wanted = False
                self._vehicles[system_id].offboard_sequence += 1
        return self.terminate(system_id) if self.config.estop_level == "terminate" else self.force_disarm(system_id)

    def set_mode(self, system_id: int, mode: Px4Mode) -> Future[CommandResult]:
        """DO_SET_MODE with PX4 custom main/sub mode."""
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is not None and mode != OFFBOARD:
                vehicle.offboard_wanted = False
                vehicle.offboard_sequence += 1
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
        result: Future[CommandResult] = Future()
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is None:
                raise ValueError(f"no vehicle with system id {system_id}")
            if vehicle.setpoint is None:
                telemetry = vehicle.telemetry
                from gcs.geometry import yaw_from_quat

                yaw = float(yaw_from_quat(telemetry.quaternion))
                nan3 = np.full(3, np.nan)
                vehicle.setpoint = position_target(0, system_id, telemetry.position_m, np.zeros(3), nan3, yaw)
            vehicle.streaming = True
            vehicle.offboard_sequence += 1
            sequence = vehicle.offboard_sequence
        attempts = self.config.offboard_attempts
        started_s = self._clock()

        def cancelled() -> bool:
            with self._lock:
                return vehicle.offboard_sequence != sequence

        def attempt(number: int) -> None:
            if cancelled():
                elapsed = self._clock() - started_s
                command = MAV.MAV_CMD_DO_SET_MODE
                result.set_result(CommandResult(system_id, command, RESULT_SUPERSEDED, number - 1, elapsed))
                return
            with self._lock:
                vehicle.offboard_wanted = True
            params = (float(MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(OFFBOARD.main), float(OFFBOARD.sub))
            inner = self.command(system_id, MAV.MAV_CMD_DO_SET_MODE, params)

            def done(f: Future[CommandResult]) -> None:
                outcome = f.result()
                request = {"result": outcome, "request": number, "requests": attempts}
                if outcome.accepted:
                    self._emit(LinkEventKind.OFFBOARD_ACCEPTED, system_id, **request)
                    result.set_result(outcome)
                    return
                with self._lock:
                    current = vehicle.offboard_sequence == sequence
                    if current:
                        vehicle.offboard_wanted = False
                if not current or outcome.result == RESULT_SUPERSEDED:
                    result.set_result(outcome)
                    return
                if number >= attempts or outcome.result == MAV.MAV_RESULT_UNSUPPORTED:
                    self._emit(LinkEventKind.OFFBOARD_FAILED, system_id, **request)
                    result.set_result(outcome)
                    return
                wait = self.config.offboard_retry_interval_s
                self._emit(LinkEventKind.OFFBOARD_RETRY, system_id, **request, retry_in_s=wait)
                with self._lock:
                    self._deferred.append((self._clock() + wait, lambda: attempt(number + 1)))

            inner.add_done_callback(done)

        with self._lock:
            self._deferred.append((self._clock() + self.config.offboard_warmup_s, lambda: attempt(1)))
        return result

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
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            if vehicle is not None:
                vehicle.streaming = False  # still in OFFBOARD: the vehicle's failsafe will follow (offboard_lost)
                vehicle.offboard_sequence += 1  # and no OFFBOARD request without a stream

    def sent_setpoint_count(self, system_id: int) -> int:
        with self._lock:
            vehicle = self._vehicles.get(system_id)
            return 0 if vehicle is None else vehicle.sent_setpoints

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

    # ----- scheduler -----
    def _time_boot_ms(self) -> int:
        return int((self._clock() - self._start_s) * 1000.0)

    def _run(self) -> None:
        if self.config.realtime_priority and hasattr(os, "sched_setscheduler"):
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
            except OSError:
                log.warning("real-time priority refused; the setpoint stream runs at normal priority")
        period = 1.0 / self.config.setpoint_rate_hz
        next_tick = time.monotonic()
        next_heartbeat = next_tick
        heartbeat = MAV.MAVLink_heartbeat_message(
            MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, MAV.MAV_STATE_ACTIVE, 3
        )
        while not self._stop.is_set():
            now = time.monotonic()
            if now < next_tick:
                time.sleep(next_tick - now)
                continue
            # Absolute deadlines keep the average rate exact; only a scheduler far behind restarts them.
            next_tick = now + period if now - next_tick > _LATE_RESYNC_PERIODS * period else next_tick + period
            self._stream_setpoints()
            if now >= next_heartbeat:
                next_heartbeat = now + GCS_HEARTBEAT_PERIOD_S
                for connection in self._connections:
                    connection.send(heartbeat, None)
            self._check_health()
            self._commands.poll()
            self._run_deferred()

    def _stream_setpoints(self) -> None:
        boot_ms = self._time_boot_ms()
        with self._lock:
            due = [(sid, v) for sid, v in self._vehicles.items() if v.streaming and v.setpoint is not None]
        stamp = time.monotonic()
        for system_id, vehicle in due:
            message = vehicle.setpoint
            assert message is not None
            message.time_boot_ms = boot_ms & 0xFFFFFFFF
            if vehicle.connection.send(message, system_id):
                vehicle.sent_setpoints += 1
                if self.record_send_times:
                    self.send_times_s.setdefault(system_id, []).append(stamp)

    def _check_health(self) -> None:
        now = self._clock()
        lost: list[int] = []
        with self._lock:
            for system_id, vehicle in self._vehicles.items():
                telemetry = vehicle.telemetry
                if telemetry.link_ok and now - telemetry.heartbeat_time_s > self.config.heartbeat_timeout_s:
                    telemetry.link_ok = False
                    lost.append(system_id)
        for system_id in lost:
            self._emit(LinkEventKind.LINK_LOST, system_id, heartbeat_timeout_s=self.config.heartbeat_timeout_s)

    def _run_deferred(self) -> None:
        now = self._clock()
        with self._lock:
            due = [fn for at, fn in self._deferred if at <= now]
            self._deferred = [(at, fn) for at, fn in self._deferred if at > now]
        for fn in due:
            fn()
