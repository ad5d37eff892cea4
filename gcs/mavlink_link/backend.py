"""PX4 vehicles over MAVLink behind the agent-backend interface (`gcs.agents.backend.AgentBackend`).

Physical agents: telemetry snapshots -> agent states; the controller's output -> the
offboard setpoint stream (position targets from the reference, or attitude targets from
the attitude command); arm / disarm / motors_off -> acknowledged MAVLink commands;
heartbeat timeout -> `link_ok` False. Position targets carry, as acceleration feed-forward,
the reference acceleration minus the rotor drag the reference motion meets (Gestelt eq. 4,
as RPT compensates it for virtual agents): PX4's position controller has no drag model, so
without it the velocity integrator has to learn the drag during the flight (the vehicle lags
its broadcast trajectory) and unlearn it at the end (it overshoots the goal). OFFBOARD is
requested (after the link's warm-up stream, with the link's bounded retries) when an armed agent
is asked to fly. A vehicle that leaves OFFBOARD on its own (a failsafe) is not asked back: its
agent reports what the autopilot does (`Telemetry.autopilot`: holding, landing), the station
follows it (MotorMode.AUTOPILOT) and the next operator command that flies the agent asks for
OFFBOARD again; so does a sequence whose requests all failed (the reason is in `status_reasons`).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Sequence
from concurrent.futures import Future

import numpy as np

from gcs.agents.backend import AgentBackend, Autopilot, MotorMode, Telemetry
from gcs.geometry import attitude_from_acceleration
from gcs.mavlink_link.commands import CommandResult
from gcs.mavlink_link.events import LinkEvent, LinkEventKind
from gcs.mavlink_link.link import MavlinkLink
from gcs.mavlink_link.protocol import AUTO_LAND, MAV, OFFBOARD
from gcs.mavlink_link.setpoints import SetpointKind, ThrustScale
from gcs.sim_agents.drag import rotor_drag_acceleration
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

COMMAND_HISTORY = 200
"""Command results kept in `command_results`."""


class MavlinkBackend(AgentBackend):
    """Agents that are PX4 vehicles reached through a `MavlinkLink`.

    Args:
        link: a started link (the backend does not own it unless `own_link`).
        system_ids: one MAVLink system id per agent, in fleet order.
        setpoints: "position" (SET_POSITION_TARGET_LOCAL_NED from the reference) or
            "attitude" (SET_ATTITUDE_TARGET from the controller output).
        thrust_scale: needed for attitude setpoints (thrust [N] -> [0, 1]).
        own_link: close the link with the backend.
        initial_positions_m: (N, 3) [m; ENU] reported until a vehicle's first position arrives
            (default: the origin).
        drag_1_s: mass-normalised rotor drag (d_x, d_y) [1/s] per agent (N, 2) (the nominal vehicle's
            `gcs.control.rpt.hover_drag_coefficients`) compensated in the acceleration feed-forward of position
            targets; None sends the reference acceleration alone.
    """

    name = "mavlink"
    simulated = False

    def __init__(
        self,
        link: MavlinkLink,
        system_ids: Sequence[int],
        *,
        setpoints: SetpointKind = "position",
        thrust_scale: ThrustScale | None = None,
        own_link: bool = False,
        initial_positions_m: np.ndarray | None = None,
        drag_1_s: np.ndarray | None = None,
    ) -> None:
        if setpoints == "attitude" and thrust_scale is None:
            raise ValueError("attitude setpoints need a thrust_scale (vehicle max thrust or hover throttle)")
        self.link = link
        self.system_ids = tuple(int(s) for s in system_ids)
        self.setpoints = setpoints
        self.thrust_scale = thrust_scale
        self._own_link = own_link
        n = len(self.system_ids)
        self.drag_1_s = None if drag_1_s is None else np.broadcast_to(np.asarray(drag_1_s, dtype=float), (n, 2))
        self._motors_off_at = np.full(n, np.nan)
        self._offboard_requested = np.zeros(n, dtype=bool)
        self._vehicle_took_over = np.zeros(n, dtype=bool)
        """The vehicle left OFFBOARD on its own, or refused it: not asked again until the agent is flown anew."""
        self._previous_mode = np.full(n, MotorMode.OFF, dtype=np.int8)
        self._offboard_text = [""] * n
        self._last_position = np.zeros((n, 3))
        if initial_positions_m is not None:
            self._last_position[:] = np.asarray(initial_positions_m, dtype=float).reshape(n, 3)
        self.command_results: deque[CommandResult] = deque(maxlen=COMMAND_HISTORY)
        self._lock = threading.Lock()
        self._index = {s: i for i, s in enumerate(self.system_ids)}
        link.subscribe(self._on_event)

    @property
    def count(self) -> int:
        return len(self.system_ids)

    def _on_event(self, event: LinkEvent) -> None:
        index = self._index.get(event.system_id)
        if index is None:
            return
        with self._lock:
            if event.kind in (LinkEventKind.OFFBOARD_LOST, LinkEventKind.DISARMED, LinkEventKind.LINK_LOST):
                self._offboard_requested[index] = False
            if event.kind in (LinkEventKind.OFFBOARD_LOST, LinkEventKind.OFFBOARD_FAILED):
                self._vehicle_took_over[index] = True
            if event.kind == LinkEventKind.OFFBOARD_RETRY:
                self._offboard_text[index] = event.detail
            elif event.kind == LinkEventKind.OFFBOARD_FAILED:
                self._offboard_text[index] = (
                    f"{event.detail}: gave up; take off, land or send a goal to try again"
                )
            elif event.kind == LinkEventKind.OFFBOARD_ACCEPTED:
                self._offboard_text[index] = ""

    def _track(self, future: Future[CommandResult]) -> None:
        future.add_done_callback(lambda f: self.command_results.append(f.result()))

    def telemetry(self) -> Telemetry:
        snapshots = self.link.snapshots()
        n = self.count
        position = self._last_position.copy()
        velocity, rates = np.zeros((n, 3)), np.zeros((n, 3))
        quaternion = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        on_ground = np.ones(n, dtype=bool)
        link_ok = np.zeros(n, dtype=bool)
        armed = np.zeros(n, dtype=bool)
        autopilot = np.full(n, Autopilot.FOLLOWING, dtype=np.int8)
        with self._lock:
            took_over = self._vehicle_took_over.copy()
            requested = self._offboard_requested.copy()
        for i, system_id in enumerate(self.system_ids):
            snap = snapshots.get(system_id)
            if snap is None:
                continue
            if np.all(np.isfinite(snap.position_m)):
                position[i] = snap.position_m
            velocity[i], quaternion[i], rates[i] = snap.velocity_m_s, snap.quaternion, snap.body_rates_rad_s
            on_ground[i] = snap.landed_state in (MAV.MAV_LANDED_STATE_ON_GROUND, MAV.MAV_LANDED_STATE_UNDEFINED)
            link_ok[i] = snap.link_ok
            armed[i] = snap.armed
            autopilot[i] = _autopilot(
                snap.armed, snap.mode == OFFBOARD, snap.mode == AUTO_LAND, bool(requested[i]), bool(took_over[i])
            )
        self._last_position = position
        state = QuadState(position, velocity, quaternion, rates, np.zeros((n, 4)))
        return Telemetry(state, on_ground, link_ok, ~armed, self._motors_off_at.copy(), autopilot)

    def feedforward_acceleration(self, reference: TrajectorySample) -> np.ndarray:
        """Acceleration feed-forward of position targets [m/s^2; ENU] (N, 3): a_r - a_drag(V_r)."""
        if self.drag_1_s is None:
            return reference.acceleration
        # d_x = d_y makes the drag nearly independent of the heading: an unset (NaN) yaw counts as east.
        _, rotation = attitude_from_acceleration(reference.acceleration, np.nan_to_num(reference.yaw))
        return reference.acceleration - rotor_drag_acceleration(rotation, self.drag_1_s, reference.velocity)

    def send_setpoints(
        self,
        attitude: AttitudeTarget,
        reference: TrajectorySample,
        mode: np.ndarray,
        *,
        kind: SetpointKind | None = None,
    ) -> None:
        """Stream each agent's setpoint by its motor mode and ask flying agents' vehicles for OFFBOARD.

        `kind` ("position" or "attitude") overrides the configured `setpoints` for this call; only
        flying agents get attitude targets, the others a position target from the reference.
        """
        kind = self.setpoints if kind is None else kind
        if kind == "attitude" and self.thrust_scale is None:
            raise ValueError("attitude setpoints need a thrust_scale (vehicle max thrust or hover throttle)")
        snapshots = self.link.snapshots()
        acceleration = self.feedforward_acceleration(reference) if kind == "position" else reference.acceleration
        mode = np.asarray(mode)
        self._note_fresh_flights(mode)
        for i, system_id in enumerate(self.system_ids):
            snap = snapshots.get(system_id)
            if snap is None or not snap.link_ok:
                continue
            if mode[i] == MotorMode.OFF:
                self.link.stop_setpoint_stream(system_id)
                continue
            if kind == "attitude" and mode[i] == MotorMode.FLY:
                self._send_attitude(i, attitude)
            else:
                self._send_position(i, reference, acceleration[i])
            if mode[i] == MotorMode.FLY and snap.armed and snap.mode != OFFBOARD:
                self._request_offboard(i)

    def _note_fresh_flights(self, mode: np.ndarray) -> None:
        """Agents flown anew (take-off, or an operator command after the vehicle took over) may ask for OFFBOARD."""
        fresh = (mode == MotorMode.FLY) & (self._previous_mode != MotorMode.FLY)
        self._previous_mode = mode.astype(np.int8).copy()
        if fresh.any():
            with self._lock:
                self._vehicle_took_over[fresh] = False
                self._offboard_requested[fresh] = False
                for index in np.flatnonzero(fresh):
                    self._offboard_text[index] = ""

    def _send_attitude(self, index: int, attitude: AttitudeTarget) -> None:
        assert self.thrust_scale is not None
        thrust = float(self.thrust_scale.normalise(attitude.thrust[index]))
        quaternion, rates = attitude.quaternion[index], attitude.body_rates[index]
        self.link.set_attitude_target(self.system_ids[index], quaternion, thrust, rates)

    def _send_position(self, index: int, reference: TrajectorySample, acceleration_m_s2: np.ndarray) -> None:
        yaw = float(reference.yaw[index]) if math.isfinite(float(reference.yaw[index])) else math.nan
        position, velocity = reference.position[index], reference.velocity[index]
        self.link.set_position_target(self.system_ids[index], position, velocity, acceleration_m_s2, yaw)

    def _request_offboard(self, index: int) -> None:
        """Start an offboard sequence unless one was asked for or the vehicle took over since the agent flew."""
        with self._lock:
            request = not self._offboard_requested[index] and not self._vehicle_took_over[index]
            self._offboard_requested[index] |= request
        if request:
            self._track(self.link.start_offboard(self.system_ids[index]))

    def status_reasons(self) -> list[str]:
        """Per agent, why its vehicle is not (yet) in OFFBOARD: refused requests, retries, giving up."""
        with self._lock:
            return list(self._offboard_text)

    def arm(self, mask: np.ndarray) -> None:
        for i in np.flatnonzero(mask):
            self._track(self.link.arm(self.system_ids[i]))

    def disarm(self, mask: np.ndarray) -> None:
        for i in np.flatnonzero(mask):
            self._track(self.link.disarm(self.system_ids[i]))

    def motors_off(self, mask: np.ndarray, at_s: float) -> None:
        for i in np.flatnonzero(mask):  # sent at once from this thread: the e-stop path
            self._track(self.link.estop(self.system_ids[i]))
        self._motors_off_at = np.where(mask, at_s, self._motors_off_at)

    def close(self) -> None:
        if self._own_link:
            self.link.close()


def _autopilot(armed: bool, offboard: bool, auto_land: bool, requested: bool, took_over: bool) -> Autopilot:
    """What one PX4 vehicle's autopilot does with our setpoints (see `Autopilot`).

    While we ask for OFFBOARD (after an operator command) the vehicle counts as switching, whatever
    mode it is still in: its failsafe moving on from hold to land is not a new take-over.
    """
    if not armed or offboard:
        return Autopilot.FOLLOWING
    if requested and not took_over:
        return Autopilot.SWITCHING
    if auto_land:
        return Autopilot.LANDING
    return Autopilot.HOLDING if took_over else Autopilot.SWITCHING
