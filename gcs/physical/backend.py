"""Physical agents: PX4 over MAVLink (`MavlinkBackend`) with motion capture as the pose source of truth.

As in Gestelt (DESIGN §5), the mocap pose of a physical drone is its position in the
virtual world: `telemetry()` puts the latest pose over the vehicle's own estimate (the
estimate is used while mocap is silent). Each pose is also forwarded to its vehicle
(VISION_POSITION_ESTIMATE or ODOMETRY, as the link is configured) from the mocap thread,
at most `forward_rate_hz`. A mocap dropout longer than the hold time makes the agent
hold where it was (its position setpoint is frozen until poses return); the planner
sees it as a static obstacle (`holding`) and its status says why (`status_reasons`).
A vehicle-side failsafe (the vehicle leaves OFFBOARD on its own, e.g. PX4's offboard-loss
failsafe to AUTO.LOITER, then AUTO.LAND) shows in the status too, with the vehicle's mode
and its STATUSTEXT, until the vehicle is back in OFFBOARD or armed again; so do refused OFFBOARD
requests (retried a bounded number of times by the link).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from gcs.agents.backend import AgentBackend, MotorMode, Telemetry
from gcs.mavlink_link.backend import MavlinkBackend
from gcs.mavlink_link.commands import CommandResult
from gcs.mavlink_link.events import LinkEvent, LinkEventKind
from gcs.mavlink_link.protocol import MAV, OFFBOARD
from gcs.mocap.base import DropoutMonitor, MocapEventKind, MocapPose
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

RATE_WINDOW_S = 2.0
"""Window over which forwarded-pose rates are measured [s]."""


class PhysicalBackend(AgentBackend):
    """MAVLink vehicles whose world poses come from motion capture.

    Args:
        mavlink: the vehicles' backend (owned: closed with this one).
        rigid_bodies: mocap rigid-body name of each agent, in fleet order.
        dropout_hold_s: mocap silence that makes an agent hold [s].
        forward_rate_hz: maximum rate of poses forwarded to each vehicle [Hz].
        clock: monotonic time [s] (the mocap sources stamp poses with the same clock).
    """

    name = "mavlink"
    simulated = False

    def __init__(
        self,
        mavlink: MavlinkBackend,
        rigid_bodies: Sequence[str],
        *,
        dropout_hold_s: float,
        forward_rate_hz: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if len(rigid_bodies) != mavlink.count:
            raise ValueError(f"{len(rigid_bodies)} rigid bodies for {mavlink.count} physical agents")
        if len(set(rigid_bodies)) != len(rigid_bodies):
            raise ValueError(f"rigid-body names must be unique: {list(rigid_bodies)}")
        self.mavlink = mavlink
        self.rigid_bodies = tuple(rigid_bodies)
        self._index = {name: i for i, name in enumerate(self.rigid_bodies)}
        self._system_index = {system_id: i for i, system_id in enumerate(mavlink.system_ids)}
        self.monitor = DropoutMonitor(self._index, dropout_hold_s, clock)
        self._clock = clock
        self._min_forward_s = 1.0 / forward_rate_hz
        n = mavlink.count
        self._last_forward_s = np.full(n, -np.inf)
        self._forward_times: list[list[float]] = [[] for _ in range(n)]
        self._lock = threading.Lock()
        self.forwarded = np.zeros(n, dtype=np.int64)
        self.held = np.zeros(n, dtype=bool)
        self._hold_m = np.zeros((n, 3))
        self._dropout_text = [""] * n
        self.dropouts = 0
        self._failsafe_text = [""] * n
        self.failsafes = 0
        """Vehicle-side failsafes seen (left OFFBOARD on their own)."""
        mavlink.link.subscribe(self._on_link_event)
        self.resources: list[Callable[[], None]] = []
        """Close functions of what this backend's agents need (mocap source, emulator), called by `close`."""

    @property
    def count(self) -> int:
        return self.mavlink.count

    @property
    def system_ids(self) -> tuple[int, ...]:
        return self.mavlink.system_ids

    # -- mocap (runs in the mocap source's thread) ---------------------------------------------
    def on_pose(self, pose: MocapPose) -> None:
        """Take one mocap pose: keep it for `telemetry` and forward it to its vehicle (rate-limited)."""
        index = self._index.get(pose.name)
        if index is None:
            return
        self.monitor.update(pose)
        with self._lock:
            if pose.time_s - self._last_forward_s[index] < self._min_forward_s * 0.9:
                return
            self._last_forward_s[index] = pose.time_s
            times = self._forward_times[index]
            times.append(pose.time_s)
            if len(times) > 1024:
                del times[:512]
        usec = int(pose.time_s * 1e6)
        if self.mavlink.link.send_mocap(self.system_ids[index], pose.position_m, pose.quaternion, usec):
            self.forwarded[index] += 1

    # -- vehicle events (run in a link thread) ----------------------------------------------------
    def _on_link_event(self, event: LinkEvent) -> None:
        index = self._system_index.get(event.system_id)
        if index is None:
            return
        kind, text = event.kind, event.text
        with self._lock:
            if kind == LinkEventKind.OFFBOARD_LOST:
                self.failsafes += 1
                self._failsafe_text[index] = text or "left OFFBOARD"
            elif kind == LinkEventKind.STATUSTEXT:
                if self._failsafe_text[index] and "failsafe" in text.lower() and text not in self._failsafe_text[index]:
                    self._failsafe_text[index] += f"; {text}"
            elif kind == LinkEventKind.ARMED or (kind == LinkEventKind.MODE_CHANGED and event.mode == OFFBOARD):
                self._failsafe_text[index] = ""

    def failsafe_texts(self) -> list[str]:
        """Per agent, what its vehicle said when it left OFFBOARD on its own ("" when none is active)."""
        with self._lock:
            return list(self._failsafe_text)

    def forward_rates_hz(self) -> list[float]:
        """Poses forwarded per second to each vehicle over the last RATE_WINDOW_S."""
        now = self._clock()
        with self._lock:
            counts = [sum(1 for t in times if now - t <= RATE_WINDOW_S) for times in self._forward_times]
        return [c / RATE_WINDOW_S for c in counts]

    # -- AgentBackend --------------------------------------------------------------------------
    def telemetry(self) -> Telemetry:
        base = self.mavlink.telemetry()
        position = base.state.position.copy()
        quaternion = base.state.quaternion.copy()
        self._follow_dropouts(position)
        for index, pose in self.monitor.latest_poses().items():
            if not self.held[index]:
                position[index] = pose.position_m
                quaternion[index] = pose.quaternion
        state = QuadState(position, base.state.velocity, quaternion, base.state.body_rates, base.state.rotor_speeds)
        return Telemetry(state, base.on_ground, base.link_ok, base.motors_off, base.motors_off_at_s, base.autopilot)

    def _follow_dropouts(self, position_m: np.ndarray) -> None:
        """Hold an agent whose mocap went silent where it is (`position_m`, (N, 3)) until its poses return."""
        for event in self.monitor.check():
            index = event.agent_id
            if event.kind == MocapEventKind.DROPOUT:
                self.held[index] = True
                self.dropouts += 1
                self._hold_m[index] = position_m[index]
                self._dropout_text[index] = f"mocap dropout ({event.detail}): holding position"
            elif event.kind == MocapEventKind.RESTORED:
                self.held[index] = False
                self._dropout_text[index] = ""

    def send_setpoints(self, attitude: AttitudeTarget, reference: TrajectorySample, mode: np.ndarray) -> None:
        held = self.held & (mode == MotorMode.FLY)
        if not held.any():
            self.mavlink.send_setpoints(attitude, reference, mode)
            return
        rows = held[:, None]
        hold = TrajectorySample(
            position=np.where(rows, self._hold_m, reference.position),
            velocity=np.where(rows, 0.0, reference.velocity),
            acceleration=np.where(rows, 0.0, reference.acceleration),
            yaw=reference.yaw,
            yaw_rate=np.where(held, 0.0, reference.yaw_rate),
            jerk=np.where(rows, 0.0, reference.jerk),
        )
        # Position targets for all: an attitude output would follow the moving reference, not the hold.
        self.mavlink.send_setpoints(attitude, hold, mode, kind="position")

    def arm(self, mask: np.ndarray) -> None:
        self.mavlink.arm(mask)

    def disarm(self, mask: np.ndarray) -> None:
        self.mavlink.disarm(mask)

    def motors_off(self, mask: np.ndarray, at_s: float) -> None:
        self.mavlink.motors_off(mask, at_s)

    def holding(self) -> np.ndarray:
        return self.held.copy()

    def status_reasons(self) -> list[str]:
        snapshots = self.mavlink.link.snapshots()
        now = self._clock()
        failsafes = self.failsafe_texts()
        offboard = self.mavlink.status_reasons()
        reasons = []
        for index, system_id in enumerate(self.system_ids):
            snap = snapshots.get(system_id)
            parts = []
            if snap is None:
                parts.append(f"no heartbeat from system id {system_id} yet")
            elif not snap.link_ok:
                parts.append(f"link lost: no heartbeat for {now - snap.heartbeat_time_s:.1f} s")
            if failsafes[index]:
                mode = snap.mode_name if snap is not None else "?"
                armed = "" if snap is None or snap.armed else ", disarmed"
                parts.append(f"vehicle failsafe: {mode}{armed} ({failsafes[index]})")
            if offboard[index]:
                parts.append(offboard[index])
            if self._dropout_text[index]:
                parts.append(self._dropout_text[index])
            elif index not in self.monitor.latest:
                parts.append(f"no mocap pose for rigid body {self.rigid_bodies[index]!r} yet")
            reasons.append("; ".join(parts))
        return reasons

    def estop_results(self) -> list[CommandResult]:
        """Force-disarm / termination results received so far (newest last)."""
        kinds = (MAV.MAV_CMD_COMPONENT_ARM_DISARM, MAV.MAV_CMD_DO_FLIGHTTERMINATION)
        return [r for r in list(self.mavlink.command_results) if r.command in kinds]

    def health(self) -> dict[str, object]:
        snapshots = self.mavlink.link.snapshots()
        return {
            "agents": self.count,
            "link_ok": [bool(snapshots[s].link_ok) if s in snapshots else False for s in self.system_ids],
            "modes": [snapshots[s].mode_name if s in snapshots else "" for s in self.system_ids],
            "garbage": self.mavlink.link.garbage_counts(),
            "mocap_forward_hz": [round(r, 1) for r in self.forward_rates_hz()],
            "mocap_forwarded": [int(v) for v in self.forwarded],
            "mocap_dropouts": self.dropouts,
            "failsafes": self.failsafes,
            "holding": [bool(v) for v in self.held],
            "commands": [_command_summary(r) for r in list(self.mavlink.command_results)[-12:]],
        }

    def close(self) -> None:
        self.mavlink.close()
        for close in reversed(self.resources):
            close()


def _command_summary(result: CommandResult) -> dict[str, object]:
    return {
        "system_id": result.system_id,
        "command": result.command,
        "result": result.result_name,
        "elapsed_ms": round(1e3 * result.elapsed_s, 2),
    }
