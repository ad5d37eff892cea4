"""Flight phases of N agents: the state machine plus our own take-off, hover and landing references.

`FlightManager` keeps the state array and the per-agent phase data (start time and
position of the take-off or landing, hold point, goal). Each control tick it turns the
telemetry (and the planner's references for agents on a mission) into one reference per
agent and a motor mode, and detects the events that end a phase (take-off complete, goal
reached, touchdown). No clock and no I/O: times are passed in (STYLE 1, 11).

A vehicle whose own autopilot takes over (`Telemetry.autopilot`: PX4's offboard-loss failsafe
holds, then lands) is followed, not fought: its agent goes to hovering (where it is, without
its goal) or landing, and flies with MotorMode.AUTOPILOT (setpoints streamed, control not
requested) until the operator flies it again (take-off, land, goal, manoeuvre). A take-off
climbs only once the vehicle follows the station's setpoints, and a vehicle that disarms
itself on the ground (after its landing, or armed too long without a take-off) is disarmed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.agents.backend import Autopilot, MotorMode, Telemetry
from gcs.agents.state_machine import (
    AIRBORNE_STATES,
    MOTORS_IDLE_STATES,
    Command,
    FlightState,
    TransitionResult,
    apply_command,
)
from gcs.geometry import yaw_from_quat
from gcs.types import TrajectorySample


@dataclass(frozen=True, slots=True)
class FlightSettings:
    """Take-off and landing profiles.

    Attributes:
        takeoff_height_m: hover height after take-off [m above the ground].
        takeoff_speed_m_s: climb rate of the take-off reference [m/s].
        landing_speed_m_s: descent rate of the landing reference [m/s].
        arrival_tolerance_m: distance to the take-off height or goal that counts as arrived [m].
        settle_speed_m_s: speed under which an arrived agent counts as settled [m/s].
        touchdown_height_m: height above the ground under which a landing agent can touch down [m].
        touchdown_hold_s: how long it must stay there, slow, to count as landed [s].
        ground_z_m: ground height [m; ENU z].
    """

    takeoff_height_m: float = 1.5
    takeoff_speed_m_s: float = 0.6
    landing_speed_m_s: float = 0.35
    arrival_tolerance_m: float = 0.15
    settle_speed_m_s: float = 0.25
    touchdown_height_m: float = 0.05
    touchdown_hold_s: float = 0.3
    ground_z_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("takeoff_height_m", "takeoff_speed_m_s", "landing_speed_m_s", "arrival_tolerance_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"flight setting {name} must be > 0")


LANDING_TARGET_BELOW_GROUND_M = 0.15
"""The landing reference ends this far below the ground [m], so the controller keeps pressing down."""


class FlightManager:
    """States and flight phases of N agents.

    Args:
        count: number of agents.
        settings: take-off and landing profiles.
        agent_ids: ids used in refusal reasons.
    """

    def __init__(self, count: int, settings: FlightSettings, agent_ids: list[int]) -> None:
        self.settings = settings
        self.agent_ids = agent_ids
        self.states = np.full(count, FlightState.DISARMED, dtype=np.int8)
        self.goal = np.full((count, 3), np.nan)
        """Goal of each agent [m; ENU], NaN rows without one."""
        self.goal_changed = np.zeros(count, dtype=bool)
        """Agents whose goal is newer than the planner's last update."""
        self.has_plan = np.zeros(count, dtype=bool)
        """Agents on a mission that the planner has planned at least once (until then they hold)."""
        self._phase_start_s = np.zeros(count)
        self._phase_start_m = np.zeros((count, 3))
        self._hold_m = np.zeros((count, 3))
        self._hold_yaw = np.zeros(count)
        self._low_since_s = np.full(count, np.nan)
        self.autopilot_in_charge = np.zeros(count, dtype=bool)
        """Agents whose vehicle flies on its own (a failsafe) until the operator flies them again."""
        self._autopilot_seen = np.full(count, Autopilot.FOLLOWING, dtype=np.int8)
        self._motors_on_seen = np.zeros(count, dtype=bool)

    @property
    def count(self) -> int:
        return int(self.states.shape[0])

    def in_states(self, *states: FlightState) -> np.ndarray:
        """(N,) bool: agents in any of `states` (a table lookup, cheaper than np.isin)."""
        table = np.zeros(len(FlightState), dtype=bool)
        table[list(states)] = True
        return table[self.states]

    def command(
        self,
        command: Command,
        selected: np.ndarray,
        telemetry: Telemetry,
        time_s: float,
        goal: np.ndarray | None = None,
    ) -> TransitionResult:
        """Apply an operator command or an event; set up the phase data of the agents that accepted it.

        Args:
            command: what to do.
            selected: (N,) bool.
            telemetry: the agents now (start positions of new phases).
            time_s: station time [s].
            goal: (N, 3) goals [m] for GOAL (rows of the selected agents are used).
        """
        before = self.states
        result = apply_command(
            before, command, selected, on_ground=telemetry.on_ground, agent_ids=self.agent_ids
        )
        accepted = result.accepted
        self.states = result.states
        position = telemetry.state.position
        yaw = yaw_from_quat(telemetry.state.quaternion)
        started = accepted & (result.states != before)
        if command == Command.GOAL and goal is not None:
            self.goal[accepted] = goal[accepted]
            self.goal_changed |= accepted
        self.has_plan &= self.states == FlightState.MISSION
        self.has_plan &= ~(accepted & (before != FlightState.MISSION))
        if command in (Command.TAKEOFF, Command.LAND):
            self._phase_start_s[started] = time_s
            self._phase_start_m[started] = position[started]
            self._hold_yaw[started] = yaw[started]
            self._low_since_s[started] = np.nan
        if command == Command.TAKEOFF:
            self._hold_m[started] = position[started]
            self._hold_m[started, 2] = self.settings.ground_z_m + self.settings.takeoff_height_m
        if command in (Command.TAKEOFF_COMPLETE, Command.GOAL_REACHED, Command.LINK_RESTORED):
            self._hold_m[started] = position[started]
            self._hold_yaw[started] = yaw[started]
        if command in _VEHICLE_EVENTS or command in (Command.LAND, Command.ESTOP, Command.DISARM, Command.TOUCHDOWN):
            self.goal[accepted] = np.nan
        if command in _TAKES_CONTROL_BACK:
            self.autopilot_in_charge[accepted] = False
        if command == Command.ARM:
            self._motors_on_seen[accepted] = False
        if command in (Command.VEHICLE_HOLD, Command.VEHICLE_LAND):
            self.autopilot_in_charge[accepted] = True
            self._hold_m[accepted] = position[accepted]
            self._hold_yaw[accepted] = yaw[accepted]
        if command == Command.VEHICLE_LAND:  # our landing reference goes down from where the vehicle is
            self._phase_start_s[accepted] = time_s
            self._phase_start_m[accepted] = position[accepted]
            self._low_since_s[accepted] = np.nan
        if command == Command.LINK_RESTORED:
            # The mission ended with the link: it hovers where it is and the goal goes, so that
            # "hovering" never reads as "arrived" (the operator sends the goal again).
            self.goal[started] = np.nan
        return result

    def references(self, time_s: float, telemetry: Telemetry, planned: TrajectorySample | None) -> TrajectorySample:
        """One reference per agent for this control tick (rows of agents on the ground hold where they are).

        Args:
            time_s: station time [s].
            telemetry: the agents now.
            planned: the planner's references (N, ...) for agents on a mission, or None.
        """
        s = self.settings
        n = self.count
        position = telemetry.state.position
        ref_position = position.copy()
        ref_velocity = np.zeros((n, 3))
        ref_acceleration = np.zeros((n, 3))
        ref_yaw = yaw_from_quat(telemetry.state.quaternion)
        ref_yaw_rate = np.zeros(n)
        ref_jerk = np.zeros((n, 3))
        elapsed = time_s - self._phase_start_s

        hold = self.in_states(FlightState.HOVERING, FlightState.LINK_LOST) | (
            self.in_states(FlightState.MISSION) & (~self.has_plan | (planned is None))
        )
        ref_position[hold] = self._hold_m[hold]
        ref_yaw[hold] = self._hold_yaw[hold]

        takeoff = self.in_states(FlightState.TAKING_OFF)
        if takeoff.any():
            start_z = self._phase_start_m[takeoff, 2]
            target_z = self._hold_m[takeoff, 2]
            ramp = s.takeoff_speed_m_s * elapsed[takeoff]
            climb = np.maximum(target_z - start_z, 0.0)
            ref_position[takeoff] = self._hold_m[takeoff]
            ref_position[takeoff, 2] = start_z + np.minimum(ramp, climb)
            # Compared on the climb, not on start + climbed: rounding can leave that a hair under the
            # target forever, and an autopilot tracking the velocity feed-forward then climbs past it.
            ref_velocity[takeoff, 2] = np.where(ramp < climb, s.takeoff_speed_m_s, 0.0)
            ref_yaw[takeoff] = self._hold_yaw[takeoff]

        landing = self.in_states(FlightState.LANDING)
        if landing.any():
            start = self._phase_start_m[landing]
            floor = s.ground_z_m - LANDING_TARGET_BELOW_GROUND_M
            z = np.maximum(start[:, 2] - s.landing_speed_m_s * elapsed[landing], floor)
            ref_position[landing] = start
            ref_position[landing, 2] = z
            ref_velocity[landing, 2] = np.where(z > floor, -s.landing_speed_m_s, 0.0)
            ref_yaw[landing] = self._hold_yaw[landing]

        mission = self.in_states(FlightState.MISSION) & ~hold
        if planned is not None and mission.any():
            ref_position[mission] = planned.position[mission]
            ref_velocity[mission] = planned.velocity[mission]
            ref_acceleration[mission] = planned.acceleration[mission]
            ref_yaw[mission] = planned.yaw[mission]
            ref_yaw_rate[mission] = planned.yaw_rate[mission]
            ref_jerk[mission] = planned.jerk[mission]
        return TrajectorySample(
            position=ref_position,
            velocity=ref_velocity,
            acceleration=ref_acceleration,
            yaw=ref_yaw,
            yaw_rate=ref_yaw_rate,
            jerk=ref_jerk,
        )

    def motor_modes(self) -> np.ndarray:
        """MotorMode (N,) int8 of each agent from its state."""
        modes = np.full(self.count, MotorMode.OFF, dtype=np.int8)
        modes[self.in_states(*AIRBORNE_STATES, FlightState.LINK_LOST)] = MotorMode.FLY
        modes[self.in_states(*MOTORS_IDLE_STATES)] = MotorMode.IDLE
        modes[(modes == MotorMode.FLY) & self.autopilot_in_charge] = MotorMode.AUTOPILOT
        return modes

    def detect_events(self, time_s: float, telemetry: Telemetry, reached: np.ndarray | None = None) -> list[Command]:
        """Apply the events that end phases this tick; returns the events that fired.

        Args:
            time_s: station time [s].
            telemetry: the agents now.
            reached: (N,) bool from the planner (PlanStatus.REACHED), or None to judge by distance.
        """
        s = self.settings
        fired = self._follow_vehicles(time_s, telemetry)
        position = telemetry.state.position
        speed = np.linalg.norm(telemetry.state.velocity, axis=1)
        settled = speed < s.settle_speed_m_s

        takeoff = self.in_states(FlightState.TAKING_OFF)
        done = takeoff & (np.abs(position[:, 2] - self._hold_m[:, 2]) < s.arrival_tolerance_m) & settled
        if done.any():
            pending_goal = done & ~np.isnan(self.goal[:, 0])
            self.command(Command.TAKEOFF_COMPLETE, done, telemetry, time_s)
            fired.append(Command.TAKEOFF_COMPLETE)
            if pending_goal.any():
                self.command(Command.GOAL, pending_goal, telemetry, time_s, goal=self.goal.copy())

        mission = self.in_states(FlightState.MISSION) & ~self.goal_changed
        near = np.linalg.norm(np.nan_to_num(position - self.goal, nan=np.inf), axis=1) < s.arrival_tolerance_m
        arrived = mission & near & settled
        if reached is not None:
            arrived |= mission & reached & settled
        if arrived.any():
            self.command(Command.GOAL_REACHED, arrived, telemetry, time_s)
            self._hold_m[arrived] = np.where(np.isnan(self.goal[arrived]), position[arrived], self.goal[arrived])
            fired.append(Command.GOAL_REACHED)

        landing = self.in_states(FlightState.LANDING)
        low = landing & (position[:, 2] < s.ground_z_m + s.touchdown_height_m) & settled
        self._low_since_s = np.where(low & np.isnan(self._low_since_s), time_s, self._low_since_s)
        self._low_since_s = np.where(low, self._low_since_s, np.nan)
        touched = low & (time_s - self._low_since_s >= s.touchdown_hold_s)
        if touched.any():
            self.command(Command.TOUCHDOWN, touched, telemetry, time_s)
            fired.append(Command.TOUCHDOWN)

        lost = ~telemetry.link_ok & ~self.in_states(FlightState.ESTOP, FlightState.LINK_LOST)
        if lost.any():
            self.command(Command.LINK_LOST, lost, telemetry, time_s)
            fired.append(Command.LINK_LOST)
        back = telemetry.link_ok & self.in_states(FlightState.LINK_LOST)
        if back.any():
            self.command(Command.LINK_RESTORED, back, telemetry, time_s)
            fired.append(Command.LINK_RESTORED)
        return fired

    def _follow_vehicles(self, time_s: float, telemetry: Telemetry) -> list[Command]:
        """The events of vehicles whose autopilot acts on its own (see the module doc)."""
        fired: list[Command] = []
        report = telemetry.autopilot_modes()
        watched = ~self.in_states(FlightState.LINK_LOST)  # a report that changed during a link loss still counts
        changed = watched & (report != self._autopilot_seen)
        self._autopilot_seen = np.where(watched, report, self._autopilot_seen).astype(np.int8)
        self.autopilot_in_charge &= report != Autopilot.FOLLOWING  # back in OFFBOARD: flown by the station again
        flown = self.in_states(*AIRBORNE_STATES)
        on_ground = telemetry.on_ground
        land = changed & flown & ((report == Autopilot.LANDING) | ((report == Autopilot.HOLDING) & on_ground))
        hold = changed & flown & (report == Autopilot.HOLDING) & ~on_ground
        for command, mask in ((Command.VEHICLE_HOLD, hold), (Command.VEHICLE_LAND, land)):
            if mask.any():
                self.command(command, mask, telemetry, time_s)
                fired.append(command)
        waiting = self.in_states(FlightState.TAKING_OFF) & (report != Autopilot.FOLLOWING)
        if waiting.any():  # the climb starts when the vehicle follows (PX4: once OFFBOARD is accepted)
            self._phase_start_s[waiting] = time_s
            self._phase_start_m[waiting] = telemetry.state.position[waiting]
        self._motors_on_seen |= ~telemetry.motors_off
        disarmed = (
            self.in_states(*MOTORS_IDLE_STATES) & telemetry.motors_off & self._motors_on_seen & telemetry.link_ok
        )
        if disarmed.any():
            self.command(Command.VEHICLE_DISARMED, disarmed, telemetry, time_s)
            fired.append(Command.VEHICLE_DISARMED)
        return fired


_VEHICLE_EVENTS = (Command.VEHICLE_HOLD, Command.VEHICLE_LAND, Command.VEHICLE_DISARMED)
_TAKES_CONTROL_BACK = (
    Command.TAKEOFF, Command.LAND, Command.GOAL, Command.MANOEUVRE, Command.ESTOP, Command.DISARM, Command.ARM,
)  # fmt: skip
"""Operator commands after which the station flies the agent again (a link loss does not: its vehicle
keeps what it was doing)."""
