"""The station: agents, flight phases, planner and controller, stepped by the scheduler's ticks.

Data flows one way (DESIGN §6): backends' telemetry -> flight phases and planner ->
references -> controller -> setpoints -> backends. Operator commands enter through
`execute` (called by the command dispatcher on the server loop). An emergency stop acts
inside `execute`: the flight states and the backends' motors change before it returns.

Threads: the ticks and every other command run on the server loop; an e-stop may come
from any thread (the REST fast lane, viser callbacks) while a tick runs. It turns the
motors off at once, then changes the flight states under `Station.lock`, which the
control and planning ticks and the other commands hold while they run.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Concatenate, ParamSpec, Protocol, TypeVar

import numpy as np
from scipy.optimize import linear_sum_assignment

from gcs.agents.backend import Autopilot, Fleet, MotorMode, Telemetry
from gcs.agents.flight import FlightManager, FlightSettings
from gcs.agents.registry import AgentRegistry, UnknownAgentError
from gcs.agents.state_machine import Command, FlightState
from gcs.control.base import Controller
from gcs.geometry import yaw_from_quat
from gcs.planning.base import PlanningInput, PlanStatus, PlanUpdate
from gcs.station.commands import AgentOutcome, CommandResult, ErrorKind, OperatorCommand
from gcs.station.manoeuvres import ManoeuvreRunner, build_manoeuvre
from gcs.station.planner_runner import PlannerRunner
from gcs.station.safety import formation, goal_rejection
from gcs.types import AttitudeTarget, TrajectorySample
from gcs.virtual_world.collision import check_swarm_collisions
from gcs.virtual_world.world import World

logger = logging.getLogger(__name__)

DEFAULT_FORMATION_SPACING_M = 1.0
"""Spacing of the goal grid when several agents get one goal [m]."""

_P = ParamSpec("_P")
_R = TypeVar("_R")


def _locked(method: Callable[Concatenate[Station, _P], _R]) -> Callable[Concatenate[Station, _P], _R]:
    """Run a station method under `Station.lock` (an e-stop from another thread waits for it to finish)."""

    @functools.wraps(method)
    def run(self: Station, *args: _P.args, **kwargs: _P.kwargs) -> _R:
        with self.lock:
            return method(self, *args, **kwargs)

    return run


@dataclass(frozen=True, slots=True)
class StationEvent:
    """Something the operator should see (a refusal, a collision, a planner failure)."""

    time_s: float
    level: str
    text: str


class StationTap(Protocol):
    """Something that watches the ticks without changing anything (`gcs.observers.recording_tap.SessionTap`)."""

    def after_physics(self, station: Station) -> None: ...

    def after_control(self, station: Station, time_s: float) -> None: ...


class Station:
    """Owns the agents' flight phases and runs the control and planning ticks.

    Args:
        world: the virtual world (goals, collisions).
        registry: the agents.
        fleet: their backends.
        planner: the current planner, in its runner (inline or in a child process).
        controller: the current controller (`select_*` swaps them).
        make_planner, make_controller: factories by name for `select_planner` / `select_controller`.
        flight: take-off and landing profiles.
        control_dt: control period [s].
        clock: monotonic time source [s] (stamps of commands and motors-off).
        formation_spacing_m: goal grid spacing for swarm goals [m].
    A planning tick that finds the previous update still running (process runner) is
    skipped and counted; control keeps sampling the references of the last finished plan.
    """

    def __init__(
        self,
        *,
        world: World,
        registry: AgentRegistry,
        fleet: Fleet,
        planner: PlannerRunner,
        controller: Controller,
        make_planner: Callable[[str], PlannerRunner],
        make_controller: Callable[[str], Controller],
        flight: FlightSettings,
        control_dt: float,
        physics_dt: float,
        planner_name: str,
        controller_name: str,
        clock: Callable[[], float] = time.monotonic,
        formation_spacing_m: float = DEFAULT_FORMATION_SPACING_M,
    ) -> None:
        self.world, self.registry, self.fleet = world, registry, fleet
        self.planner, self.controller = planner, controller
        self.planner_name, self.controller_name = planner_name, controller_name
        self._make_planner, self._make_controller = make_planner, make_controller
        self.flight = FlightManager(registry.count, flight, registry.ids)
        self.control_dt, self.physics_dt = control_dt, physics_dt
        self.clock = clock
        self.formation_spacing_m = formation_spacing_m
        self.time_s = 0.0
        n = registry.count
        self.telemetry: Telemetry = fleet.telemetry()
        self.reference: TrajectorySample = TrajectorySample.hold(self.telemetry.state.position)
        self.attitude: AttitudeTarget | None = None
        self.plan_status = np.full(n, PlanStatus.IDLE, dtype=np.int8)
        self.plan_messages: tuple[str, ...] = ("",) * n
        self.collisions = check_swarm_collisions(
            world, self.telemetry.state.position, registry.radius_m, active=np.zeros(n, bool)
        )
        self.collision_count = 0
        self.planner_errors = 0
        self.events: deque[StationEvent] = deque(maxlen=200)
        self.event_serial = 0
        self.planning_skipped = 0
        """Planning ticks skipped because the previous update was still running."""
        self.planning_update_s: deque[float] = deque(maxlen=512)
        self._pending: tuple[np.ndarray, np.ndarray] | None = None
        self._goal_serial = np.zeros(n, dtype=np.int64)
        self._has_table = False
        self.manoeuvres = ManoeuvreRunner(n)
        """Identification manoeuvres being flown (their agents are in the mission state, not planned)."""
        self.taps: list[StationTap] = []
        """Observers (the session recorder) told after every physics batch and control tick."""
        self.tap_every_steps = 0
        """With taps, physics batches end on every this many steps (the recorded state rate); 0: as scheduled."""
        self._physics_steps = 0
        self.lock = threading.RLock()
        """Held by the control and planning ticks and the commands; an e-stop's state change waits for it."""
        self._motors_off_lock = threading.Lock()
        """Serialises motors_off calls from several threads (backends see one at a time)."""

    # -- ticks -------------------------------------------------------------------------------
    def physics(self, steps: int) -> None:
        """Advance `steps` physics steps; with taps, in batches ending on every `tap_every_steps`-th step."""
        every = self.tap_every_steps if self.taps else 0
        while steps > 0:
            batch = steps if every <= 0 else min(steps, every - self._physics_steps % every)
            self.fleet.advance(batch)
            self._physics_steps += batch
            self.time_s += batch * self.physics_dt
            steps -= batch
            for tap in self.taps:
                tap.after_physics(self)

    @_locked
    def control(self, time_s: float) -> None:
        """Control tick: phase events, references, controller, setpoints, collision check."""
        telemetry = self.fleet.telemetry()
        self.telemetry = telemetry
        reached = (self.plan_status == PlanStatus.REACHED) & ~self.manoeuvres.active
        for event in self.flight.detect_events(time_s, telemetry, reached):
            if event == Command.GOAL_REACHED:
                self.plan_status[self.flight.in_states(FlightState.HOVERING)] = PlanStatus.IDLE
        mission = self.flight.in_states(FlightState.MISSION)
        planned = self._sample_planner(time_s) if mission.any() else None
        reference = self.flight.references(time_s, telemetry, planned)
        reference, finished = self.manoeuvres.apply(time_s, reference, self.flight.in_states(FlightState.MISSION))
        if finished.any():  # ended, or its partner in a pair left the mission: hover where it is
            self.flight.command(Command.GOAL_REACHED, finished, telemetry, time_s)
        modes = self.flight.motor_modes()
        # Integrators run only where the vehicle flies this controller's output (not a PX4 before OFFBOARD).
        flying = (modes == MotorMode.FLY) & (telemetry.autopilot_modes() == Autopilot.FOLLOWING)
        if not flying.all():
            self.controller.reset(~flying)
        attitude = self.controller.compute(telemetry.state, reference, self.control_dt)
        self.fleet.send_setpoints(attitude, reference, modes)
        self.reference, self.attitude = reference, attitude
        airborne = ~telemetry.on_ground
        report = check_swarm_collisions(self.world, telemetry.state.position, self.registry.radius_m, active=airborne)
        new = report.colliding & ~self.collisions.colliding
        if new.any():
            self.collision_count += int(new.sum())
            ids = ", ".join(str(self.registry.ids[i]) for i in np.flatnonzero(new))
            self._event("warning", f"collision: agent(s) {ids} inside an obstacle's or another agent's safety radius")
        self.collisions = report
        for tap in self.taps:
            tap.after_control(self, time_s)

    @_locked
    def planning(self, time_s: float) -> None:
        """Planning tick: the planner sees every agent; agents on a mission are the active ones."""
        runner = self.planner
        if self._pending is not None:
            result = runner.poll()
            if result is None:
                self.planning_skipped += 1
                return
            mission, serial = self._pending
            self._pending = None
            self._apply_plan(result, mission, serial)
        telemetry = self.telemetry
        mission = self.flight.in_states(FlightState.MISSION) & ~self.manoeuvres.active
        inputs = PlanningInput(
            time_s=time_s,
            position=telemetry.state.position.copy(),
            velocity=telemetry.state.velocity.copy(),
            yaw=yaw_from_quat(telemetry.state.quaternion),
            goal=np.where(mission[:, None], self.flight.goal, np.nan),
            active=mission,
            radius=self.registry.radius_m,
            static=self.flight.in_states(FlightState.LINK_LOST) | self.fleet.holding(),
        )
        self._pending = (mission, self._goal_serial.copy())
        runner.submit(inputs)
        if not runner.busy:  # inline: already done
            result = runner.poll()
            self._pending = None
            if result is not None:
                self._apply_plan(result, mission, self._goal_serial.copy())

    def _apply_plan(self, result: PlanUpdate | BaseException, mission: np.ndarray, serial: np.ndarray) -> None:
        self.planning_update_s.append(self.planner.last_update_s)
        if isinstance(result, BaseException):  # a planner bug must not stop the loops: agents hold position
            self.planner_errors += 1
            logger.error("planner %s failed: %r", self.planner_name, result)
            self._event("error", f"planner {self.planner_name} failed: {result}")
            return
        self._has_table = True
        # Goals given after the inputs were taken stay "changed" until the next update sees them.
        seen = mission & (self._goal_serial == serial) & self.flight.in_states(FlightState.MISSION)
        self.flight.goal_changed &= ~seen
        self.flight.has_plan |= seen
        mission = mission & self.flight.in_states(FlightState.MISSION)
        status = np.asarray(result.status, dtype=np.int8)
        failed = mission & np.isin(status, (PlanStatus.NO_PATH, PlanStatus.REJECTED)) & (status != self.plan_status)
        for index in np.flatnonzero(failed):
            text = result.messages[index] or PlanStatus(int(status[index])).name.lower().replace("_", " ")
            self._event("warning", f"agent {self.registry.ids[index]}: {text}")
        self.plan_status = status.copy()
        self.plan_messages = tuple(result.messages)

    def _sample_planner(self, time_s: float) -> TrajectorySample | None:
        return self.planner.sample(time_s) if self._has_table else None

    def preview(self, agent_index: int) -> np.ndarray:
        """The planned path of one agent (P, 3) [m] for drawing."""
        return self.planner.preview(agent_index) if self._has_table else np.zeros((0, 3))

    def close(self) -> None:
        """Stop the planner process."""
        self.planner.close()

    # -- commands ----------------------------------------------------------------------------
    def execute(self, command: OperatorCommand) -> CommandResult:
        """Run one operator command now; returns per-agent outcomes (never raises for user errors).

        An e-stop may be executed from any thread; every other command from the server loop.
        """
        received = command.received_at_s or self.clock()
        try:
            selected = self.registry.select(command.agent_ids)  # the registry is fixed after start-up
        except UnknownAgentError as error:
            with self.lock:
                return self._result(command.command.label, (), "unknown_agent", str(error), received)
        if command.command == Command.ESTOP:  # the fast lane: motors off without waiting for a tick
            return self._estop(selected, received)
        with self.lock:
            return self._execute(command, selected, received)

    def _execute(self, command: OperatorCommand, selected: np.ndarray, received: float) -> CommandResult:
        name = command.command.label
        if command.command == Command.MANOEUVRE:
            return self._manoeuvre(command, selected, received)
        if command.command not in (Command.ARM, Command.DISARM, Command.TAKEOFF, Command.LAND, Command.GOAL):
            return self._result(name, (), "bad_request", f"{name} is not an operator command", received)
        goals = None
        invalid: dict[int, str] = {}
        if command.command == Command.GOAL:
            if command.goal_m is None:
                return self._result(name, (), "bad_request", "a goal command needs goal_m", received)
            goals, invalid = self._goals(selected, np.asarray(command.goal_m, dtype=float), command.spacing_m)
            for index in invalid:
                selected[index] = False
            self._goal_serial[selected] += 1
        telemetry = self.fleet.telemetry()
        result = self.flight.command(command.command, selected, telemetry, self.time_s, goal=goals)
        if command.command == Command.GOAL and self.manoeuvres.active[result.accepted].any():
            orphans = self.manoeuvres.cancel(result.accepted) & ~result.accepted
            self.flight.command(Command.GOAL_REACHED, orphans, telemetry, self.time_s)
        if command.command == Command.ARM:
            self.fleet.arm(result.accepted)
        elif command.command == Command.DISARM:
            self.fleet.disarm(result.accepted)
        outcomes = []
        for row in np.flatnonzero(selected | np.isin(np.arange(self.registry.count), list(invalid))):
            index = int(row)
            agent_id = self.registry.ids[index]
            state = FlightState(int(self.flight.states[index])).label
            if index in invalid:
                outcomes.append(AgentOutcome(agent_id, False, state, invalid[index]))
            elif result.accepted[index]:
                goal = None if goals is None else _point(goals[index])
                outcomes.append(AgentOutcome(agent_id, True, state, None, goal))
            else:
                outcomes.append(AgentOutcome(agent_id, False, state, result.reasons[index]))
        kind: ErrorKind | None = None
        if not result.accepted.any():
            kind = "invalid_goal" if invalid and len(invalid) == len(outcomes) else "illegal_transition"
        refused = [o.reason for o in outcomes if not o.accepted and o.reason]
        message = "; ".join(refused) if refused else f"{name}: {int(result.accepted.sum())} agent(s)"
        return self._result(name, tuple(outcomes), kind, message, received)

    def _manoeuvre(self, command: OperatorCommand, selected: np.ndarray, received: float) -> CommandResult:
        """Start an identification manoeuvre on the hovering agents of `selected` (refused: 422 with the reason)."""
        if command.manoeuvre is None:
            return self._result("manoeuvre", (), "bad_request", "a manoeuvre command needs a manoeuvre", received)
        telemetry = self.fleet.telemetry()
        rows = np.flatnonzero(selected & self.flight.in_states(FlightState.HOVERING))
        manoeuvre = None
        if rows.size:
            try:
                manoeuvre = build_manoeuvre(
                    command.manoeuvre, telemetry.state.position[rows], self.world, self.registry.radius_m[rows]
                )
            except ValueError as error:
                return self._result("manoeuvre", (), "bad_request", str(error), received)
        result = self.flight.command(Command.MANOEUVRE, selected, telemetry, self.time_s)
        outcomes = tuple(
            AgentOutcome(self.registry.ids[i], bool(result.accepted[i]), FlightState(int(self.flight.states[i])).label,
                         result.reasons.get(int(i)))
            for i in np.flatnonzero(selected)
        )
        if manoeuvre is None or not result.accepted.any():
            return self._result("manoeuvre", outcomes, "illegal_transition",
                                "; ".join(o.reason for o in outcomes if o.reason), received)
        self.flight.goal[result.accepted] = np.nan
        self.plan_status[result.accepted] = PlanStatus.IDLE
        self.manoeuvres.start(rows, manoeuvre, self.time_s)
        ids = ", ".join(str(self.registry.ids[i]) for i in rows)
        self._event("info", f"manoeuvre {manoeuvre.name} ({manoeuvre.duration_s:.0f} s): agent(s) {ids}")
        return self._result("manoeuvre", outcomes, None, f"manoeuvre {manoeuvre.name}: {rows.size} agent(s)", received)

    def _estop(self, selected: np.ndarray, received: float) -> CommandResult:
        with self._motors_off_lock:  # first, and without the station lock: a running tick does not delay it
            self.fleet.motors_off(selected, self.clock())
        with self.lock:  # then the states, once a running tick is done (its setpoints find the motors off)
            self.flight.command(Command.ESTOP, selected, self.telemetry, self.time_s)
            outcomes = tuple(
                AgentOutcome(self.registry.ids[i], True, FlightState.ESTOP.label) for i in np.flatnonzero(selected)
            )
            self._event("error", f"E-STOP: motors off for {len(outcomes)} agent(s)")
            return self._result("estop", outcomes, None, f"estop: {len(outcomes)} agent(s)", received)

    def _goals(
        self, selected: np.ndarray, center_m: np.ndarray, spacing_m: float | None
    ) -> tuple[np.ndarray, dict[int, str]]:
        rows = np.flatnonzero(selected)
        goals = np.full((self.registry.count, 3), np.nan)
        if rows.size == 1:
            goals[rows] = center_m
        else:
            slots = formation(center_m, rows.size, spacing_m or self.formation_spacing_m)
            # Give each agent the nearest free slot (minimum total distance), so paths cross less.
            start = self.telemetry.state.position[rows]
            cost = np.linalg.norm(start[:, None, :2] - slots[None, :, :2], axis=-1)
            agent_order, slot_order = linear_sum_assignment(cost)
            goals[rows[agent_order]] = slots[slot_order]
        invalid = {}
        for index in rows:
            why = goal_rejection(self.world, goals[index], float(self.registry.radius_m[index]), self.ground_z_m)
            if why is not None:
                invalid[int(index)] = f"agent {self.registry.ids[index]}: {why}"
        return goals, invalid

    @property
    def ground_z_m(self) -> float:
        return self.flight.settings.ground_z_m

    def select_planner(self, name: str) -> str:
        """Swap the planner (ValueError for an unknown name); agents on a mission hold until it plans."""
        runner = self._make_planner(name)  # a process start: outside the lock an e-stop may need
        with self.lock:
            old, self.planner, self.planner_name = self.planner, runner, name
            self._pending, self._has_table = None, False
            mission = self.flight.in_states(FlightState.MISSION)
            self.flight.goal_changed |= mission
            self.flight.has_plan &= ~mission
            self._goal_serial[mission] += 1
            self._event("info", f"planner: {name}")
        old.close()
        return name

    @_locked
    def select_controller(self, name: str) -> str:
        """Swap the controller (ValueError for an unknown name)."""
        self.controller, self.controller_name = self._make_controller(name), name
        self._event("info", f"controller: {name}")
        return name

    def estop_all(self) -> None:
        """Motors off for every agent (shutdown, loop failure); from any thread."""
        self._estop(np.ones(self.registry.count, dtype=bool), self.clock())

    # -- helpers -----------------------------------------------------------------------------
    def _event(self, level: str, text: str) -> None:
        self.events.append(StationEvent(self.time_s, level, text))
        self.event_serial += 1

    def _result(
        self, name: str, outcomes: tuple[AgentOutcome, ...], error: ErrorKind | None, message: str, received: float
    ) -> CommandResult:
        if error is not None:
            self._event("warning", message)
        return CommandResult(name, outcomes, error, message, received, self.clock())


def _point(values: np.ndarray) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))
