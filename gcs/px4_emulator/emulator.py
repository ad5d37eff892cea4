"""PX4-compatible vehicle emulator: our simulator behind one MAVLink UDP endpoint per vehicle.

Like PX4 SITL, vehicle i binds its own UDP socket and sends to the ground station at
(gcs_host, base_port + i) (or all to base_port with `shared_port`); it replies to whoever
talks to it. One process hosts many vehicles: one receiver thread (a selector over all
sockets) queues messages, one loop thread runs on absolute deadlines at `control_rate_hz`:
it handles the queue (PX4 behaviour in `Px4Behaviour`), runs the PX4-like position
controller, steps the vectorized simulator in real time and sends telemetry at PX4 rates.
Faults (latency, packet loss, link drop, uplink drop) are injected at the socket boundary.
"""

from __future__ import annotations

import heapq
import logging
import queue
import selectors
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np
from pydantic import Field

from gcs.control.base import attitude_target_from_acceleration
from gcs.geometry import quat_from_yaw, yaw_from_quat
from gcs.mavlink_link.connection import ConnectionStats, FrameDecoder
from gcs.mavlink_link.protocol import AUTOPILOT_COMPONENT_ID, MAV, new_codec, pack
from gcs.mavlink_link.scheduler import RealTimeLoop
from gcs.px4_emulator.control import Px4PositionGains, position_control
from gcs.px4_emulator.telemetry import (
    STREAM_PERIODS_S,
    BodyState,
    autopilot_version,
    home_position,
    param_value,
    stream_message,
)
from gcs.px4_emulator.vehicle import FlightIntent, PhysicsView, Px4Behaviour
from gcs.sim_agents import InnerLoopState, Simulator, inner_loop_step
from gcs.types import AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import StrictModel, load_vehicle

log = logging.getLogger(__name__)

MAX_CATCH_UP_STEPS = 100
"""Physics steps done at most in one tick when the loop fell behind (then it slips real time)."""
BATTERY_DRAIN_PER_S = 1.0 / 420.0
"""Charge fraction used per armed second (NUSwarm: ~7 min flight)."""
MAX_TILT_RAD = 0.7854
"""MPC_TILTMAX_AIR, 45 degrees [rad]."""
_RECEIVE_POLL_S = 0.1
_RESYNC_PERIODS = 11
"""The control loop restarts its deadlines when it is more than this many periods late."""


class EmulatorConfig(StrictModel):
    """Settings of `gcs sitl` (pydantic)."""

    count: int = Field(default=1, ge=1, le=250)
    base_port: int = Field(default=14540, ge=1, le=65535)
    """Vehicle i sends to gcs_host:(base_port + i) (PX4 SITL convention)."""
    shared_port: bool = False
    """All vehicles send to base_port (one udpin socket on the GCS side hears them all)."""
    gcs_host: str = "127.0.0.1"
    bind_host: str = "127.0.0.1"
    local_base_port: int = Field(default=0, ge=0, le=65535)
    """Vehicle i binds local_base_port + i (PX4: 14580); 0 = ephemeral ports."""
    system_id_base: int = Field(default=1, ge=1, le=250)
    vehicle: str = "nuswarm_physical"
    """Vehicle config name or path; the default is the higher-fidelity emulated 'physical' twin."""
    apply_effects: bool = True
    physics_rate_hz: float = Field(default=500.0, gt=0.0)
    control_rate_hz: float = Field(default=100.0, gt=0.0)
    spacing_m: float = 1.0
    """Vehicles start on the ground along world x, this far apart [m]."""
    start_positions_m: list[tuple[float, float, float]] | None = None
    """Start (home) position of each vehicle [m; ENU]; overrides `spacing_m` (one row per vehicle)."""
    latency_s: float = Field(default=0.0, ge=0.0)
    """Injected one-way delay on every frame in and out [s]."""
    loss_probability: float = Field(default=0.0, ge=0.0, le=1.0)
    telemetry_scale: float = Field(default=1.0, gt=0.0)
    """Multiplies every telemetry rate (benchmarks lower it)."""
    params: dict[str, float] = Field(default_factory=dict)
    """PX4 parameter overrides (see emulator_vehicle.DEFAULT_PARAMS)."""
    signing_key_hex: str | None = None
    seed: int = 0


@dataclass(slots=True)
class _Endpoint:
    index: int
    system_id: int
    sock: socket.socket
    remote: tuple[str, int]
    codec: MAV.MAVLink
    decoder: FrameDecoder
    stats: ConnectionStats
    link_down: bool = False
    uplink_down: bool = False


class VehicleEmulator:
    """N emulated PX4 quadrotors (see module doc). Use `start()` / `close()` or a `with` block."""

    def __init__(self, config: EmulatorConfig | None = None) -> None:
        self.config = cfg = config or EmulatorConfig()
        self.vehicle = load_vehicle(cfg.vehicle)
        start = np.zeros((cfg.count, 3))
        start[:, 0] = cfg.spacing_m * np.arange(cfg.count)
        if cfg.start_positions_m is not None:
            if len(cfg.start_positions_m) != cfg.count:
                raise ValueError(f"start_positions_m has {len(cfg.start_positions_m)} rows for {cfg.count} vehicles")
            start = np.asarray(cfg.start_positions_m, dtype=float).reshape(cfg.count, 3)
        self.simulator = Simulator(
            self.vehicle, cfg.count, rate_hz=cfg.physics_rate_hz, seed=cfg.seed,
            initial_state=QuadState.at_rest(start, 0.0), apply_effects=cfg.apply_effects,
        )  # fmt: skip
        self.behaviours = [
            Px4Behaviour(cfg.system_id_base + i, start[i], cfg.params) for i in range(cfg.count)
        ]
        key = bytes.fromhex(cfg.signing_key_hex) if cfg.signing_key_hex else None
        self._selector = selectors.DefaultSelector()
        self.endpoints: list[_Endpoint] = []
        for i in range(cfg.count):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind((cfg.bind_host, cfg.local_base_port + i if cfg.local_base_port else 0))
            sock.setblocking(False)
            system_id = cfg.system_id_base + i
            stats = ConnectionStats()
            remote = (cfg.gcs_host, cfg.base_port + (0 if cfg.shared_port else i))
            endpoint = _Endpoint(
                i, system_id, sock, remote, new_codec(system_id, AUTOPILOT_COMPONENT_ID, key),
                FrameDecoder(stats, key, datagrams=True), stats,
            )  # fmt: skip
            self.endpoints.append(endpoint)
            self._selector.register(sock, selectors.EVENT_READ, endpoint)
        self._gains = Px4PositionGains()
        self._integral = np.zeros((cfg.count, 3))
        self._inbox: queue.Queue[tuple[float, int, MAV.MAVLink_message]] = queue.Queue()
        self._outbox: list[tuple[float, int, int, bytes]] = []
        self._out_seq = 0
        self._rng = np.random.default_rng(cfg.seed)
        self._stop = threading.Event()
        self._receiver: threading.Thread | None = None
        self._loop = RealTimeLoop(
            self._control_tick, 1.0 / cfg.control_rate_hz, name="sitl-loop", resync_periods=_RESYNC_PERIODS
        )
        self._t0 = time.monotonic()
        self._steps_done = 0
        self._next_stream = dict.fromkeys(STREAM_PERIODS_S, 0.0)
        self._armed_time = np.zeros(cfg.count)
        self._loop_state = InnerLoopState.initial(self.simulator.state.body_rates)
        self.lock = threading.Lock()
        """Held while the loop updates the state; take it to read `simulator`/`behaviours` consistently."""

    # ----- lifecycle -----
    @property
    def local_ports(self) -> list[int]:
        return [int(e.sock.getsockname()[1]) for e in self.endpoints]

    @property
    def tick_overruns(self) -> int:
        """Control ticks that began more than one period late."""
        return self._loop.overruns

    def start(self) -> VehicleEmulator:
        self._t0 = time.monotonic()
        self._receiver = threading.Thread(target=self._receive_loop, name="sitl-rx", daemon=True)
        self._receiver.start()
        self._loop.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._loop.close()
        if self._receiver is not None:
            self._receiver.join(timeout=2.0)
        for endpoint in self.endpoints:
            endpoint.sock.close()
        self._selector.close()

    def __enter__(self) -> VehicleEmulator:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.close()

    def set_link_down(self, index: int, down: bool) -> None:
        """Drop (True) or restore (False) all traffic of vehicle `index` (a radio link cut)."""
        self.endpoints[index].link_down = down

    def set_uplink_down(self, index: int, down: bool) -> None:
        """Drop (True) or restore (False) what the ground station sends to vehicle `index`, while its
        telemetry still comes down (a one-way radio fault: the offboard stream stops reaching it)."""
        self.endpoints[index].uplink_down = down

    def now_s(self) -> float:
        """Time since boot [s]."""
        return time.monotonic() - self._t0

    # ----- I/O -----
    def _lost(self, endpoint: _Endpoint) -> bool:
        p = self.config.loss_probability
        return endpoint.link_down or (p > 0.0 and self._rng.random() < p)

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            for key, _ in self._selector.select(timeout=_RECEIVE_POLL_S):
                endpoint: _Endpoint = key.data
                try:
                    data, address = endpoint.sock.recvfrom(65_535)
                except OSError:
                    continue
                if endpoint.uplink_down or self._lost(endpoint):
                    continue
                endpoint.stats.datagrams += 1
                messages = endpoint.decoder.decode(data, address)
                if messages:
                    endpoint.remote = (str(address[0]), int(address[1]))  # PX4 answers its partner
                arrival = self.now_s() + self.config.latency_s
                for message in messages:
                    self._inbox.put((arrival, endpoint.index, message))

    def _send(self, index: int, message: MAV.MAVLink_message, now_s: float) -> None:
        endpoint = self.endpoints[index]
        data = pack(endpoint.codec, message)
        if self.config.latency_s > 0.0:
            heapq.heappush(self._outbox, (now_s + self.config.latency_s, self._out_seq, index, data))
            self._out_seq += 1
        else:
            self._transmit(endpoint, data)

    def _transmit(self, endpoint: _Endpoint, data: bytes) -> None:
        if self._lost(endpoint):
            return
        try:
            endpoint.sock.sendto(data, endpoint.remote)
            endpoint.stats.messages_sent += 1
        except OSError:
            endpoint.stats.send_errors += 1

    def _flush_outbox(self, now_s: float) -> None:
        while self._outbox and self._outbox[0][0] <= now_s:
            _, _, index, data = heapq.heappop(self._outbox)
            self._transmit(self.endpoints[index], data)

    # ----- the loop -----
    def _control_tick(self) -> None:
        try:
            with self.lock:
                self._tick(self.now_s(), self._loop.period_s)
        except Exception:  # one bad tick must not stop the vehicles
            log.exception("emulator tick failed")

    def _tick(self, now_s: float, period_s: float) -> None:
        self._drain_inbox(now_s)
        state = self.simulator.state
        landed = self.simulator.landed
        battery = np.clip(1.0 - BATTERY_DRAIN_PER_S * self._armed_time, 0.0, 1.0)
        yaw = yaw_from_quat(state.quaternion)
        intents = [
            b.update(
                now_s, PhysicsView(state.position[i], state.velocity[i], float(yaw[i]), bool(landed[i]), battery[i])
            )
            for i, b in enumerate(self.behaviours)
        ]
        command, off = self._commands(intents, state, yaw, period_s)
        self._armed_time += np.where(off, 0.0, period_s)
        steps = min(round(now_s * self.config.physics_rate_hz) - self._steps_done, MAX_CATCH_UP_STEPS)
        if steps > 0:
            self._advance(command, off, steps)
            self._steps_done += steps
        self._send_telemetry(now_s, battery)
        self._flush_outbox(now_s)

    def _commands(
        self, intents: list[FlightIntent], state: QuadState, yaw: np.ndarray, period_s: float
    ) -> tuple[AttitudeTarget, np.ndarray]:
        kinds = np.array([i.kind for i in intents])
        reference_position = np.array([i.position_m for i in intents])
        reference_velocity = np.array([i.velocity_m_s for i in intents])
        reference_acceleration = np.array([i.acceleration_m_s2 for i in intents])
        reference_yaw = np.array([i.yaw_rad for i in intents])
        reference_yaw = np.where(np.isfinite(reference_yaw), reference_yaw, yaw)
        flying = kinds == "position"
        self._integral[~flying] = 0.0
        acceleration, self._integral = position_control(
            state.position, state.velocity, reference_position, reference_velocity, reference_acceleration,
            np.isfinite(reference_position), self._integral, period_s, self._gains,
        )  # fmt: skip
        reference = TrajectorySample.hold(state.position, reference_yaw)
        target = attitude_target_from_acceleration(
            acceleration, reference, self.simulator.params, max_tilt_rad=MAX_TILT_RAD
        )
        thrust = target.thrust.copy()
        quaternion = target.quaternion.copy()
        rates = target.body_rates.copy()
        max_thrust = self.simulator.params.max_thrust
        for i, intent in enumerate(intents):
            if intent.kind == "attitude":
                thrust[i] = intent.thrust_normalised * max_thrust[i]
                quaternion[i] = intent.quaternion
                rates[i] = intent.body_rates_rad_s
            elif intent.kind in ("idle", "off"):
                thrust[i] = 0.0
                quaternion[i] = quat_from_yaw(np.array(yaw[i]))
                rates[i] = 0.0
        return AttitudeTarget(thrust, quaternion, rates, acceleration), kinds == "off"

    def _advance(self, command: AttitudeTarget, off: np.ndarray, steps: int) -> None:
        sim = self.simulator
        if not off.any():
            sim.step(command, steps)
            return
        # The motors of some vehicles are stopped: run the inner loop here and zero their rotors.
        for _ in range(steps):
            state = sim.state
            rotor_command, self._loop_state = inner_loop_step(
                state.quaternion, state.body_rates, command, self._loop_state, sim.dt,
                gains=sim.gains, landed=sim.landed,
            )  # fmt: skip
            rotor_command[off] = 0.0
            sim.step_rotor_speeds(rotor_command, 1)

    def _body(self, i: int, now_s: float, battery: np.ndarray) -> BodyState:
        s = self.simulator.state
        return BodyState(now_s, s.position[i], s.velocity[i], s.quaternion[i], s.body_rates[i], float(battery[i]))

    def _send_telemetry(self, now_s: float, battery: np.ndarray) -> None:
        for i, behaviour in enumerate(self.behaviours):
            for severity, text in behaviour.pending_text:
                self._send(i, MAV.MAVLink_statustext_message(severity, text.encode()[:50]), now_s)
            behaviour.pending_text.clear()
        for name, period in STREAM_PERIODS_S.items():
            if now_s < self._next_stream[name]:
                continue
            self._next_stream[name] = now_s + period / self.config.telemetry_scale
            for i, behaviour in enumerate(self.behaviours):
                self._send(i, stream_message(name, behaviour, self._body(i, now_s, battery)), now_s)

    def _drain_inbox(self, now_s: float) -> None:
        held: list[tuple[float, int, MAV.MAVLink_message]] = []
        while True:
            try:
                item = self._inbox.get_nowait()
            except queue.Empty:
                break
            if item[0] > now_s:
                held.append(item)
                continue
            _, index, message = item
            try:
                replies = self._handle(index, message, now_s)
            except Exception:  # a malformed request must not stop the vehicle
                log.exception("emulated vehicle %d failed on %s", index, message.get_type())
                command = getattr(message, "command", None)
                replies = [] if command is None else [MAV.MAVLink_command_ack_message(command, MAV.MAV_RESULT_FAILED)]
            for reply in replies:
                self._send(index, reply, now_s)
        for item in held:
            self._inbox.put(item)

    def _handle(self, index: int, message: MAV.MAVLink_message, now_s: float) -> list[MAV.MAVLink_message]:
        behaviour = self.behaviours[index]
        name = message.get_type()
        if getattr(message, "target_system", behaviour.system_id) not in (0, behaviour.system_id):
            return []
        params = behaviour.params
        names = list(params)
        if name == "PARAM_REQUEST_LIST":
            return [param_value(k, params[k], j, len(names)) for j, k in enumerate(names)]
        if name in ("PARAM_REQUEST_READ", "PARAM_SET"):
            key = message.param_id if isinstance(message.param_id, str) else message.param_id.decode()
            key = key.rstrip("\x00")
            if name == "PARAM_REQUEST_READ" and message.param_index >= 0 and message.param_index < len(names):
                key = names[message.param_index]
            if key not in params:
                return []
            if name == "PARAM_SET":
                params[key] = float(message.param_value)
            return [param_value(key, params[key], names.index(key), len(names))]
        if name == "TIMESYNC" and message.tc1 == 0:
            return [MAV.MAVLink_timesync_message(int(now_s * 1e9), message.ts1)]
        if name in ("COMMAND_LONG", "COMMAND_INT"):
            command = int(message.command)
            body = self._body(index, now_s, np.ones(len(self.behaviours)))
            if command == MAV.MAV_CMD_REQUEST_MESSAGE or command == MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
                wanted = MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                if command == MAV.MAV_CMD_REQUEST_MESSAGE:
                    wanted = round(message.param1) if np.isfinite(message.param1) else -1
                reply = self._requested(wanted, behaviour, body)
                result = MAV.MAV_RESULT_ACCEPTED if reply is not None else MAV.MAV_RESULT_UNSUPPORTED
                ack = MAV.MAVLink_command_ack_message(command, result)
                return [ack] if reply is None else [ack, reply]
        return behaviour.handle(message, now_s)

    def _requested(self, message_id: int, behaviour: Px4Behaviour, body: BodyState) -> MAV.MAVLink_message | None:
        if message_id == MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return autopilot_version(behaviour.system_id)
        if message_id == MAV.MAVLINK_MSG_ID_HOME_POSITION:
            return home_position(behaviour, body)
        for stream in STREAM_PERIODS_S:
            if getattr(MAV, f"MAVLINK_MSG_ID_{stream}", None) == message_id:
                return stream_message(stream, behaviour, body)
        return None
