"""Telemetry ingest: MAVLink messages of one vehicle -> an ENU/FLU state snapshot.

`VehicleTelemetry` is the mutable record the link updates from its reader threads (under
the link's lock); `VehicleSnapshot` is the frozen copy handed out. All frame conversion
goes through `gcs.frames`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from gcs import frames
from gcs.mavlink_link.protocol import MAV, Px4Mode, mode_from_custom

STATUS_TEXT_HISTORY = 20
"""STATUSTEXT lines kept per vehicle."""
_MILLIVOLTS_PER_VOLT = 1000.0
_CELL_VOLTAGE_UNKNOWN = 65535


@dataclass(frozen=True, slots=True)
class VehicleSnapshot:
    """What the link knows about one vehicle at `time_s`.

    Attributes:
        system_id: MAVLink system id.
        link_ok: heartbeats arrive within the configured timeout.
        armed: from HEARTBEAT base_mode.
        mode: decoded PX4 mode (None before the first heartbeat or for unknown modes).
        landed_state: MAV_LANDED_STATE from EXTENDED_SYS_STATE (0 = unknown).
        position_m: [m; ENU world] (3,); NaN until LOCAL_POSITION_NED or ODOMETRY arrives.
        velocity_m_s: [m/s; ENU world] (3,).
        quaternion: attitude wxyz body(FLU)->world(ENU) (4,).
        body_rates_rad_s: [rad/s; FLU] (3,).
        position_time_s, attitude_time_s, heartbeat_time_s: monotonic receive times [s] (NaN: never).
        battery_voltage_v: [V], NaN if unknown; battery_remaining: fraction 0..1, NaN if unknown.
        status_texts: the latest STATUSTEXT lines, oldest first, as (severity, text).
        time_s: when the snapshot was taken [s, monotonic].
    """

    system_id: int
    link_ok: bool
    armed: bool
    mode: Px4Mode | None
    custom_mode: int
    landed_state: int
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    quaternion: np.ndarray
    body_rates_rad_s: np.ndarray
    position_time_s: float
    attitude_time_s: float
    heartbeat_time_s: float
    battery_voltage_v: float
    battery_remaining: float
    status_texts: tuple[tuple[int, str], ...]
    time_s: float

    @property
    def mode_name(self) -> str:
        return self.mode.name if self.mode is not None else f"custom:{self.custom_mode:#x}"

    @property
    def on_ground(self) -> bool:
        return self.landed_state == MAV.MAV_LANDED_STATE_ON_GROUND


@dataclass(slots=True)
class VehicleTelemetry:
    """Mutable per-vehicle record; `apply` ingests one message."""

    system_id: int
    link_ok: bool = False
    armed: bool = False
    custom_mode: int = 0
    base_mode: int = 0
    landed_state: int = MAV.MAV_LANDED_STATE_UNDEFINED
    position_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    body_rates_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    position_time_s: float = math.nan
    attitude_time_s: float = math.nan
    heartbeat_time_s: float = math.nan
    battery_voltage_v: float = math.nan
    battery_remaining: float = math.nan
    status_texts: deque[tuple[int, str]] = field(default_factory=lambda: deque(maxlen=STATUS_TEXT_HISTORY))

    @property
    def mode(self) -> Px4Mode | None:
        return mode_from_custom(self.custom_mode) if self.base_mode & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None

    def apply(self, message: MAV.MAVLink_message, now_s: float) -> None:
        """Update from one message received at `now_s` [s, monotonic]."""
        handler = _HANDLERS.get(message.get_type())
        if handler is not None:
            handler(self, message, now_s)

    def snapshot(self, now_s: float) -> VehicleSnapshot:
        return VehicleSnapshot(
            system_id=self.system_id,
            link_ok=self.link_ok,
            armed=self.armed,
            mode=self.mode,
            custom_mode=self.custom_mode,
            landed_state=self.landed_state,
            position_m=self.position_m.copy(),
            velocity_m_s=self.velocity_m_s.copy(),
            quaternion=self.quaternion.copy(),
            body_rates_rad_s=self.body_rates_rad_s.copy(),
            position_time_s=self.position_time_s,
            attitude_time_s=self.attitude_time_s,
            heartbeat_time_s=self.heartbeat_time_s,
            battery_voltage_v=self.battery_voltage_v,
            battery_remaining=self.battery_remaining,
            status_texts=tuple(self.status_texts),
            time_s=now_s,
        )


def _heartbeat(t: VehicleTelemetry, m: MAV.MAVLink_heartbeat_message, now_s: float) -> None:
    t.base_mode = int(m.base_mode)
    t.custom_mode = int(m.custom_mode)
    t.armed = bool(m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
    t.heartbeat_time_s = now_s


def _local_position(t: VehicleTelemetry, m: MAV.MAVLink_local_position_ned_message, now_s: float) -> None:
    t.position_m = frames.ned_to_enu(np.array([m.x, m.y, m.z]))
    t.velocity_m_s = frames.ned_to_enu(np.array([m.vx, m.vy, m.vz]))
    t.position_time_s = now_s


def _attitude_quaternion(t: VehicleTelemetry, m: MAV.MAVLink_attitude_quaternion_message, now_s: float) -> None:
    t.quaternion = frames.quat_ned_frd_to_enu_flu(np.array([m.q1, m.q2, m.q3, m.q4]))
    t.body_rates_rad_s = frames.frd_to_flu(np.array([m.rollspeed, m.pitchspeed, m.yawspeed]))
    t.attitude_time_s = now_s


def _odometry(t: VehicleTelemetry, m: MAV.MAVLink_odometry_message, now_s: float) -> None:
    if m.frame_id not in (MAV.MAV_FRAME_LOCAL_NED, MAV.MAV_FRAME_LOCAL_FRD):
        return
    t.position_m = frames.ned_to_enu(np.array([m.x, m.y, m.z]))
    q_ned = np.array(m.q, dtype=float)
    t.quaternion = frames.quat_ned_frd_to_enu_flu(q_ned)
    velocity = np.array([m.vx, m.vy, m.vz])
    if m.child_frame_id == MAV.MAV_FRAME_BODY_FRD:  # velocity in the body frame: rotate to the world
        from gcs.geometry import rotate

        velocity = rotate(q_ned, velocity)
    t.velocity_m_s = frames.ned_to_enu(velocity)
    t.body_rates_rad_s = frames.frd_to_flu(np.array([m.rollspeed, m.pitchspeed, m.yawspeed]))
    t.position_time_s = t.attitude_time_s = now_s


def _extended_sys_state(t: VehicleTelemetry, m: MAV.MAVLink_extended_sys_state_message, now_s: float) -> None:
    t.landed_state = int(m.landed_state)


def _sys_status(t: VehicleTelemetry, m: MAV.MAVLink_sys_status_message, now_s: float) -> None:
    if m.voltage_battery not in (0, 0xFFFF):
        t.battery_voltage_v = m.voltage_battery / _MILLIVOLTS_PER_VOLT
    if 0 <= m.battery_remaining <= 100:
        t.battery_remaining = m.battery_remaining / 100.0


def _battery_status(t: VehicleTelemetry, m: MAV.MAVLink_battery_status_message, now_s: float) -> None:
    cells = [v for v in m.voltages if v != _CELL_VOLTAGE_UNKNOWN]
    if cells:
        t.battery_voltage_v = sum(cells) / _MILLIVOLTS_PER_VOLT
    if 0 <= m.battery_remaining <= 100:
        t.battery_remaining = m.battery_remaining / 100.0


def _status_text(t: VehicleTelemetry, m: MAV.MAVLink_statustext_message, now_s: float) -> None:
    text = m.text if isinstance(m.text, str) else bytes(m.text).decode("utf-8", "replace")
    t.status_texts.append((int(m.severity), text.rstrip("\x00")))


_HANDLERS = {
    "HEARTBEAT": _heartbeat,
    "LOCAL_POSITION_NED": _local_position,
    "ATTITUDE_QUATERNION": _attitude_quaternion,
    "ODOMETRY": _odometry,
    "EXTENDED_SYS_STATE": _extended_sys_state,
    "SYS_STATUS": _sys_status,
    "BATTERY_STATUS": _battery_status,
    "STATUSTEXT": _status_text,
}
