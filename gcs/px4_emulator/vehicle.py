"""PX4 behaviour of one emulated vehicle: commands, modes, arming, offboard and failsafes (no I/O).

`Px4Behaviour.handle(message, now)` returns the replies to send; `update(now, physics)`
runs the mode logic once per control tick and says what the vehicle should fly
(`FlightIntent`). Results follow PX4's commander: ACCEPTED, DENIED (a failed check),
TEMPORARILY_REJECTED (a mode not available now, e.g. OFFBOARD without a setpoint stream),
UNSUPPORTED (unknown commands).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from gcs import frames
from gcs.mavlink_link.protocol import (
    ATTITUDE_IGNORE_ATTITUDE,
    ATTITUDE_IGNORE_BODY_RATES,
    AUTO_LAND,
    AUTO_LOITER,
    AUTO_TAKEOFF,
    FORCE_DISARM_MAGIC,
    IGNORE_ACCELERATION,
    IGNORE_POSITION,
    IGNORE_VELOCITY,
    IGNORE_YAW,
    MAV,
    OFFBOARD,
    POSCTL,
    Px4Mode,
    mode_from_numbers,
)

OFFBOARD_MIN_RATE_HZ = 2.0
"""PX4 accepts OFFBOARD only while setpoints arrive faster than this [Hz]."""
OFFBOARD_RATE_WINDOW_S = 1.0
DEFAULT_PARAMS: dict[str, float] = {
    "COM_OF_LOSS_T": 1.0,  # offboard signal lost after this silence [s]
    "COM_OBL_HOLD_T": 2.0,  # hold this long after offboard loss, then land [s] (emulator-specific)
    "COM_DISARM_LAND": 1.0,  # auto-disarm after landing [s]
    "COM_DISARM_PRFLT": 10.0,  # auto-disarm when armed on the ground without taking off [s]
    "MIS_TAKEOFF_ALT": 2.5,  # AUTO.TAKEOFF height above home [m]
    "MPC_TKO_SPEED": 1.5,  # take-off climb rate [m/s]
    "MPC_LAND_SPEED": 0.7,  # landing descent rate [m/s]
    "BAT_LOW_THR": 0.15,  # arming denied below this charge fraction
    "MAV_SYS_ID": 1.0,
}
_ARMABLE_MODES = (POSCTL, AUTO_LOITER, AUTO_TAKEOFF, OFFBOARD)
_STATUS_INFO = MAV.MAV_SEVERITY_INFO
_STATUS_CRITICAL = MAV.MAV_SEVERITY_CRITICAL


def _whole(value: float) -> int:
    """A command parameter as an integer; NaN (MAVLink's "unused") is 0."""
    return round(value) if math.isfinite(value) else 0


@dataclass(frozen=True, slots=True)
class PhysicsView:
    """What the behaviour needs to know about the simulated body (ENU)."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    yaw_rad: float
    landed: bool
    battery_fraction: float


@dataclass(slots=True)
class FlightIntent:
    """What to fly this tick (ENU, NaN = not given).

    kind: "off" (motors stopped), "idle" (armed on the ground), "position" (position /
    velocity / acceleration reference for the PX4-like controller), "attitude" (direct
    attitude + normalised thrust).
    """

    kind: str
    position_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    velocity_m_s: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    acceleration_m_s2: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    yaw_rad: float = math.nan
    quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    thrust_normalised: float = 0.0
    body_rates_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))


class Px4Behaviour:
    """Commander + navigator behaviour of one PX4 multicopter.

    Args:
        system_id: its MAVLink system id.
        home_m: home position [m; ENU].
        params: overrides of DEFAULT_PARAMS.
    """

    def __init__(self, system_id: int, home_m: np.ndarray, params: dict[str, float] | None = None) -> None:
        self.system_id = system_id
        self.params = {**DEFAULT_PARAMS, **(params or {}), "MAV_SYS_ID": float(system_id)}
        self.home_m = np.asarray(home_m, dtype=float).copy()
        self.armed = False
        self.terminated = False
        self.mode: Px4Mode = POSCTL
        self.setpoint_times: deque[float] = deque()
        self.setpoint: FlightIntent | None = None
        self.hold_m = self.home_m.copy()
        self.hold_yaw_rad = 0.0
        self.mode_since_s = 0.0
        self.armed_since_s = 0.0
        self.landed_since_s: float | None = 0.0
        self.failsafe_hold_since_s: float | None = None
        self.mocap_messages = 0
        self.setpoints_received = 0
        self.last_gcs_heartbeat_s = -math.inf
        self.pending_text: list[tuple[int, str]] = []
        self._takeoff_start_z = 0.0
        self._physics: PhysicsView | None = None

    # ----- state queries -----
    def offboard_signal(self, now_s: float) -> bool:
        """Setpoints arrive with gaps shorter than 1 / 2 Hz and the last is younger than COM_OF_LOSS_T.

        Like PX4's commander this looks at the age of the latest setpoint, so a client that
        sends one setpoint and then streams (MAVSDK's offboard start) is accepted at once.
        """
        self._trim(now_s)
        if not self.setpoint_times:
            return False
        age = now_s - self.setpoint_times[-1]
        return age < min(self.params["COM_OF_LOSS_T"], 1.0 / OFFBOARD_MIN_RATE_HZ)

    def offboard_lost(self, now_s: float) -> bool:
        """No setpoint for COM_OF_LOSS_T: the offboard failsafe engages."""
        return not self.setpoint_times or now_s - self.setpoint_times[-1] > self.params["COM_OF_LOSS_T"]

    def landed_state(self) -> int:
        physics = self._physics
        if physics is None or not self.armed or self.terminated:
            return MAV.MAV_LANDED_STATE_ON_GROUND if physics is None or physics.landed else MAV.MAV_LANDED_STATE_IN_AIR
        if physics.landed:
            return MAV.MAV_LANDED_STATE_ON_GROUND
        if self.mode == AUTO_LAND:
            return MAV.MAV_LANDED_STATE_LANDING
        if self.mode == AUTO_TAKEOFF:
            return MAV.MAV_LANDED_STATE_TAKEOFF
        return MAV.MAV_LANDED_STATE_IN_AIR

    def _trim(self, now_s: float) -> None:
        while self.setpoint_times and now_s - self.setpoint_times[0] > OFFBOARD_RATE_WINDOW_S:
            self.setpoint_times.popleft()

    def _say(self, severity: int, text: str) -> None:
        self.pending_text.append((severity, text))

    def _set_mode(self, mode: Px4Mode, now_s: float) -> None:
        if mode == self.mode:
            return
        self.mode = mode
        self.mode_since_s = now_s
        if self._physics is not None and mode in (AUTO_LOITER, POSCTL, AUTO_LAND, AUTO_TAKEOFF):
            self.hold_m = self._physics.position_m.copy()
            self.hold_yaw_rad = self._physics.yaw_rad
            self._takeoff_start_z = float(self._physics.position_m[2])
        if mode != AUTO_LOITER:
            self.failsafe_hold_since_s = None

    # ----- incoming messages -----
    def handle(self, message: MAV.MAVLink_message, now_s: float) -> list[MAV.MAVLink_message]:
        """Replies to one message addressed to (or broadcast at) this vehicle."""
        name = message.get_type()
        target = getattr(message, "target_system", self.system_id)
        if target not in (0, self.system_id):
            return []
        if name in ("COMMAND_LONG", "COMMAND_INT"):
            return [self._command(message, now_s)]
        if name == "SET_POSITION_TARGET_LOCAL_NED":
            self._position_setpoint(message, now_s)
        elif name == "SET_ATTITUDE_TARGET":
            self._attitude_setpoint(message, now_s)
        elif name in ("VISION_POSITION_ESTIMATE", "ODOMETRY", "ATT_POS_MOCAP"):
            self.mocap_messages += 1
        elif name == "HEARTBEAT":
            self.last_gcs_heartbeat_s = now_s
        return []

    def _note_setpoint(self, now_s: float) -> None:
        self.setpoint_times.append(now_s)
        self.setpoints_received += 1
        self._trim(now_s)

    def _position_setpoint(self, m: MAV.MAVLink_set_position_target_local_ned_message, now_s: float) -> None:
        if m.coordinate_frame not in (MAV.MAV_FRAME_LOCAL_NED, MAV.MAV_FRAME_LOCAL_OFFSET_NED):
            return
        mask = int(m.type_mask)
        nan3 = np.full(3, np.nan)
        intent = FlightIntent("position")
        intent.position_m = nan3 if mask & IGNORE_POSITION else frames.ned_to_enu(np.array([m.x, m.y, m.z]))
        intent.velocity_m_s = nan3 if mask & IGNORE_VELOCITY else frames.ned_to_enu(np.array([m.vx, m.vy, m.vz]))
        intent.acceleration_m_s2 = (
            nan3 if mask & IGNORE_ACCELERATION else frames.ned_to_enu(np.array([m.afx, m.afy, m.afz]))
        )
        intent.yaw_rad = math.nan if mask & IGNORE_YAW else float(frames.yaw_ned_to_enu(m.yaw))
        self.setpoint = intent
        self._note_setpoint(now_s)

    def _attitude_setpoint(self, m: MAV.MAVLink_set_attitude_target_message, now_s: float) -> None:
        intent = FlightIntent("attitude")
        mask = int(m.type_mask)
        if not mask & ATTITUDE_IGNORE_ATTITUDE:
            q = np.array(m.q, dtype=float)
            if np.linalg.norm(q) > 0.5:
                intent.quaternion = frames.quat_ned_frd_to_enu_flu(q / np.linalg.norm(q))
        if not mask & ATTITUDE_IGNORE_BODY_RATES:
            rates = np.array([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate])
            intent.body_rates_rad_s = frames.frd_to_flu(rates)
        intent.thrust_normalised = float(np.clip(m.thrust, 0.0, 1.0)) if math.isfinite(m.thrust) else 0.0
        self.setpoint = intent
        self._note_setpoint(now_s)

    def _ack(self, command: int, result: int) -> MAV.MAVLink_command_ack_message:
        return MAV.MAVLink_command_ack_message(command, result)

    def _command(self, m: MAV.MAVLink_message, now_s: float) -> MAV.MAVLink_message:
        command = int(m.command)
        handler = _COMMANDS.get(command)
        if handler is None:
            return self._ack(command, MAV.MAV_RESULT_UNSUPPORTED)
        return self._ack(command, handler(self, m, now_s))

    def _arm_disarm(self, m: MAV.MAVLink_message, now_s: float) -> int:
        physics = self._physics
        landed = physics is None or physics.landed
        if _whole(m.param1) >= 1:
            if self.armed:
                return MAV.MAV_RESULT_ACCEPTED
            forced = _whole(m.param2) == FORCE_DISARM_MAGIC
            if not forced:
                if not landed:
                    self._say(_STATUS_CRITICAL, "Arming denied: vehicle not landed")
                    return MAV.MAV_RESULT_DENIED
                if physics is not None and physics.battery_fraction < self.params["BAT_LOW_THR"]:
                    self._say(_STATUS_CRITICAL, "Arming denied: low battery")
                    return MAV.MAV_RESULT_DENIED
                if self.mode not in _ARMABLE_MODES:
                    self._say(_STATUS_CRITICAL, f"Arming denied: not armable in {self.mode.name}")
                    return MAV.MAV_RESULT_DENIED
                if self.mode == OFFBOARD and not self.offboard_signal(now_s):
                    self._say(_STATUS_CRITICAL, "Arming denied: offboard signal not present")
                    return MAV.MAV_RESULT_DENIED
            self.armed = True
            self.terminated = False
            self.armed_since_s = now_s
            self._say(_STATUS_INFO, "Armed by external command")
            return MAV.MAV_RESULT_ACCEPTED
        if _whole(m.param2) == FORCE_DISARM_MAGIC:
            self.armed = False
            self._say(_STATUS_CRITICAL, "Disarmed by external command (forced)")
            return MAV.MAV_RESULT_ACCEPTED
        if not self.armed:
            return MAV.MAV_RESULT_ACCEPTED
        if not landed:
            self._say(_STATUS_CRITICAL, "Disarming denied: not landed")
            return MAV.MAV_RESULT_DENIED
        self.armed = False
        self._say(_STATUS_INFO, "Disarmed by external command")
        return MAV.MAV_RESULT_ACCEPTED

    def _do_set_mode(self, m: MAV.MAVLink_message, now_s: float) -> int:
        if not _whole(m.param1) & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return MAV.MAV_RESULT_UNSUPPORTED
        mode = mode_from_numbers(_whole(m.param2), _whole(m.param3))
        if mode is None or mode not in (POSCTL, AUTO_LOITER, AUTO_LAND, AUTO_TAKEOFF, OFFBOARD):
            return MAV.MAV_RESULT_UNSUPPORTED
        if mode == OFFBOARD and not self.offboard_signal(now_s):
            self._say(_STATUS_CRITICAL, "Switching to Offboard is currently not available")
            return MAV.MAV_RESULT_TEMPORARILY_REJECTED
        self._set_mode(mode, now_s)
        return MAV.MAV_RESULT_ACCEPTED

    def _takeoff(self, m: MAV.MAVLink_message, now_s: float) -> int:
        if not self.armed:
            self._say(_STATUS_CRITICAL, "Takeoff denied: disarmed")
            return MAV.MAV_RESULT_DENIED
        self._set_mode(AUTO_TAKEOFF, now_s)
        return MAV.MAV_RESULT_ACCEPTED

    def _land(self, m: MAV.MAVLink_message, now_s: float) -> int:
        self._set_mode(AUTO_LAND, now_s)
        return MAV.MAV_RESULT_ACCEPTED

    def _terminate(self, m: MAV.MAVLink_message, now_s: float) -> int:
        if _whole(m.param1) >= 1:
            self.terminated = True
            self.armed = False
            self._say(_STATUS_CRITICAL, "Flight termination active")
        return MAV.MAV_RESULT_ACCEPTED

    def _accept(self, m: MAV.MAVLink_message, now_s: float) -> int:
        return MAV.MAV_RESULT_ACCEPTED

    # ----- mode logic, once per control tick -----
    def update(self, now_s: float, physics: PhysicsView) -> FlightIntent:
        """Advance timers and failsafes, then say what to fly."""
        self._physics = physics
        if physics.landed:
            self.landed_since_s = now_s if self.landed_since_s is None else self.landed_since_s
        else:
            self.landed_since_s = None
        if not self.armed or self.terminated:
            return FlightIntent("off")
        landed_for = 0.0 if self.landed_since_s is None else now_s - self.landed_since_s
        if self.mode == OFFBOARD and self.offboard_lost(now_s):
            self._say(_STATUS_CRITICAL, "Failsafe: offboard signal lost, holding")
            self._set_mode(AUTO_LOITER, now_s)
            self.failsafe_hold_since_s = now_s
        hold_since = self.failsafe_hold_since_s
        if hold_since is not None and now_s - hold_since > self.params["COM_OBL_HOLD_T"]:
            self._say(_STATUS_CRITICAL, "Failsafe: landing")
            self._set_mode(AUTO_LAND, now_s)
        if self.mode == AUTO_LAND and landed_for > self.params["COM_DISARM_LAND"]:
            self.armed = False
            self._say(_STATUS_INFO, "Landing detected; disarmed")
            self._set_mode(AUTO_LOITER, now_s)
            return FlightIntent("off")
        if self.mode != OFFBOARD and self.mode != AUTO_TAKEOFF and physics.landed:
            if now_s - self.armed_since_s > self.params["COM_DISARM_PRFLT"] and landed_for > 1.0:
                self.armed = False
                self._say(_STATUS_INFO, "Disarmed: no takeoff")
                return FlightIntent("off")
            return FlightIntent("idle")
        if self.mode == OFFBOARD and self.setpoint is not None:
            return self.setpoint
        return self._navigator(now_s)

    def _navigator(self, now_s: float) -> FlightIntent:
        intent = FlightIntent("position", yaw_rad=self.hold_yaw_rad)
        hold = self.hold_m
        if self.mode == AUTO_TAKEOFF:
            target_z = float(self.home_m[2]) + self.params["MIS_TAKEOFF_ALT"]
            speed = self.params["MPC_TKO_SPEED"]
            z = min(self._takeoff_start_z + speed * (now_s - self.mode_since_s), target_z)
            intent.position_m = np.array([hold[0], hold[1], z])
            intent.velocity_m_s = np.array([0.0, 0.0, speed if z < target_z else 0.0])
            if z >= target_z:
                self._set_mode(AUTO_LOITER, now_s)
        elif self.mode == AUTO_LAND:
            intent.position_m = np.array([hold[0], hold[1], np.nan])
            intent.velocity_m_s = np.array([0.0, 0.0, -self.params["MPC_LAND_SPEED"]])
        else:
            intent.position_m = hold.copy()
            intent.velocity_m_s = np.zeros(3)
        return intent


_COMMANDS = {
    MAV.MAV_CMD_COMPONENT_ARM_DISARM: Px4Behaviour._arm_disarm,
    MAV.MAV_CMD_DO_SET_MODE: Px4Behaviour._do_set_mode,
    MAV.MAV_CMD_NAV_TAKEOFF: Px4Behaviour._takeoff,
    MAV.MAV_CMD_NAV_LAND: Px4Behaviour._land,
    MAV.MAV_CMD_DO_FLIGHTTERMINATION: Px4Behaviour._terminate,
    MAV.MAV_CMD_SET_MESSAGE_INTERVAL: Px4Behaviour._accept,
}
