"""The headless scenario runner: world + agents + planner + controller on a simulated clock.

Three nested rates (DESIGN §6 data flow): the physics steps at `physics_hz` (500 Hz), the
controller runs at `control_hz` (50 Hz) on `planner.sample(t)` with its command held in
between, and the planner's `update` runs at `planning_hz` (10 Hz), in the reference of every
`control_hz / planning_hz`-th tick of the shared closed loop (`gcs.headless.loop.closed_loop`).
No wall clock drives the loop (it runs as fast as it computes); the wall time of each planner update is
measured for the metrics. Pure with respect to files: `run_scenario` returns a
`ScenarioRun`; `gcs.headless.scenario_report` turns it into the metrics JSON and the PNG.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from gcs.control.registry import make_controller
from gcs.geometry import yaw_from_quat
from gcs.headless.loop import ControlTick, ControlTiming, closed_loop
from gcs.headless.scenario_file import PointMassSpec, ScenarioFile
from gcs.planning.base import Planner, PlanningInput, PlanStatus
from gcs.planning.registry import make_planner
from gcs.sim_agents.simulator import Simulator
from gcs.types import AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import load_vehicle
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world


@dataclass(frozen=True, slots=True)
class PointMassState:
    """Positions [m; ENU] (N, 3), velocities [m/s; ENU] (N, 3) and headings [rad] (N,) of point masses."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray


class PointMassDynamics:
    """N ideal point masses tracking the reference (see `PointMassSpec`), for planner studies."""

    def __init__(self, start: np.ndarray, spec: PointMassSpec, dt: float) -> None:
        self.position = start.astype(float).copy()
        self.velocity = np.zeros_like(self.position)
        self.yaw = np.zeros(start.shape[0])
        self.spec, self.dt = spec, dt

    @property
    def state(self) -> PointMassState:
        return PointMassState(self.position, self.velocity, self.yaw)

    def step(self, reference: TrajectorySample, steps: int) -> None:
        tau = self.spec.velocity_time_constant_s
        lag_only = self.spec.mode == "velocity_lag"
        for _ in range(steps):
            a = (reference.velocity - self.velocity) / tau
            if not lag_only:
                a = a + reference.acceleration + (reference.position - self.position) / (4.0 * tau * tau)
            norm = np.linalg.norm(a, axis=1, keepdims=True)
            a *= np.minimum(1.0, self.spec.max_acceleration_m_s2 / np.maximum(norm, 1e-9))
            self.velocity = self.velocity + a * self.dt
            self.position = self.position + self.velocity * self.dt
        self.yaw = np.asarray(reference.yaw, dtype=float).copy()


class FollowReference:
    """The law of point masses: they track the reference themselves, so the reference is the command."""

    def compute(self, state: object, reference: TrajectorySample, dt: float) -> TrajectorySample:
        return reference


def _quadrotors(spec: ScenarioFile, start: np.ndarray) -> Simulator:
    """Our simulator (DESIGN §2), every vehicle at rest at `start` with its rotors at hover speed."""
    vehicle = load_vehicle(spec.vehicle)
    state = QuadState.at_rest(start, rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)
    return Simulator(vehicle, spec.count, rate_hz=spec.rates.physics_hz, seed=spec.seed, initial_state=state)


def _kinematics(state: QuadState | PointMassState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Copies of the positions (N, 3) [m] and velocities (N, 3) [m/s], and the headings (N,) [rad]."""
    yaw = state.yaw if isinstance(state, PointMassState) else yaw_from_quat(state.quaternion)
    return state.position.copy(), state.velocity.copy(), yaw


class _PlanningTicks:
    """The reference of each control tick: the planner updated every `controls_per_plan` ticks, then sampled.

    Records each update's status and wall time, and whether every agent has reached its goal.
    """

    def __init__(
        self, planner: Planner, spec: ScenarioFile, radius: np.ndarray, progress: Callable[[float], None] | None
    ) -> None:
        self.planner, self.spec, self.radius, self.progress = planner, spec, radius, progress
        self.goals = spec.goal_positions()
        self.controls_per_plan = max(1, round(spec.rates.control_hz / spec.rates.planning_hz))
        self.statuses: list[np.ndarray] = []
        self.calls_s: list[float] = []
        self.messages: tuple[str, ...] = ("",) * spec.count
        self.all_reached = False

    def __call__(self, tick: int, time_s: float, state: QuadState | PointMassState) -> TrajectorySample:
        if tick % self.controls_per_plan == 0:
            self._update(time_s, state)
        return self.planner.sample(time_s)

    def _update(self, time_s: float, state: QuadState | PointMassState) -> None:
        position, velocity, yaw = _kinematics(state)
        active = np.ones(self.spec.count, dtype=bool)
        inputs = PlanningInput(time_s, position, velocity, yaw, self.goals, active, self.radius)
        began = time.perf_counter()
        update = self.planner.update(inputs)
        self.calls_s.append(time.perf_counter() - began)
        self.statuses.append(update.status.copy())
        self.messages = update.messages
        if self.progress is not None:
            self.progress(time_s)
        stop = self.spec.stop_when_all_reached
        self.all_reached = stop and _all_reached(update.status, position, self.goals, self.spec.goal_tolerance_m)


@dataclass(frozen=True)
class ScenarioRun:
    """What a scenario run recorded, at the control rate.

    Attributes:
        spec: the scenario.
        world: the world it ran in.
        t: times [s], (T,).
        position: [m; ENU], (T, N, 3).
        reference: reference positions [m], (T, N, 3).
        goal: goals [m], (N, 3), NaN rows without goal.
        radius: collision radius per agent [m], (N,).
        status: planner status per planning tick, (P, N) PlanStatus values.
        messages: planner messages of the last update.
        planner_call_s: wall time of each planner update [s], (P,).
        replan_s: wall time of each single-agent replan [s] where the planner reports it.
        wall_s: wall time of the whole run [s].
        replan_cpu_s: CPU time of the planning thread in each single-agent replan [s] (same
            order as `replan_s`; less sensitive than wall time to other processes on the machine).
    """

    spec: ScenarioFile
    world: World
    t: np.ndarray
    position: np.ndarray
    reference: np.ndarray
    goal: np.ndarray
    radius: np.ndarray
    status: np.ndarray
    messages: tuple[str, ...]
    planner_call_s: np.ndarray
    replan_s: np.ndarray
    wall_s: float
    replan_cpu_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sensing_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Wall time of each update's sensing + map update of all agents [s] (`pipeline` with `map: sensed`)."""


def run_scenario(
    spec: ScenarioFile,
    *,
    world: World | None = None,
    progress: Callable[[float], None] | None = None,
) -> ScenarioRun:
    """Run `spec` headless and record it.

    Args:
        spec: the validated scenario.
        world: a world to use instead of loading `spec.world` (e.g. a re-seeded forest).
        progress: called with the simulated time [s] after every planning tick.
    """
    began = time.perf_counter()
    world = load_world(spec.world) if world is None else world
    starts = spec.start_positions()
    radius_m = spec.collision_radius_m or load_vehicle(spec.vehicle).collision_radius_m
    radius = np.full(spec.count, float(radius_m))
    planner = make_planner(spec.planner, world, spec.planner_config, count=spec.count, seed=spec.seed)
    timing = ControlTiming.of(1.0 / spec.rates.physics_hz, spec.rates.control_hz, spec.duration_s)
    planning = _PlanningTicks(planner, spec, radius, progress)
    times, positions, references = [], [], []
    for tick in _fly(spec, starts, planning, timing):
        times.append(tick.time_s)
        positions.append(tick.state.position.copy())
        references.append(tick.reference.position)
        if planning.all_reached:
            break
    return ScenarioRun(
        spec=spec,
        world=world,
        t=np.array(times),
        position=np.stack(positions),
        reference=np.stack(references),
        goal=planning.goals,
        radius=radius,
        status=np.stack(planning.statuses),
        messages=tuple(planning.messages),
        planner_call_s=np.array(planning.calls_s),
        replan_s=_timings(planner, "replan_durations_s"),
        wall_s=time.perf_counter() - began,
        replan_cpu_s=_timings(planner, "replan_cpu_s"),
        sensing_s=_timings(planner, "sensing_durations_s"),
    )


def _fly(
    spec: ScenarioFile, starts: np.ndarray, planning: _PlanningTicks, timing: ControlTiming
) -> Iterator[ControlTick[QuadState, AttitudeTarget]] | Iterator[ControlTick[PointMassState, TrajectorySample]]:
    """The closed loop of the scenario's dynamics: quadrotors with their controller, or point masses."""
    ticks, control_dt_s, steps = timing.ticks, timing.control_dt_s, timing.steps_per_control
    if spec.dynamics == "point_mass":
        masses = PointMassDynamics(starts, spec.point_mass, 1.0 / spec.rates.physics_hz)
        return closed_loop(
            masses, FollowReference(), planning, ticks=ticks, control_dt_s=control_dt_s, steps_per_control=steps
        )
    simulator = _quadrotors(spec, starts)
    controller = make_controller(spec.controller, simulator.params, spec.controller_config)
    return closed_loop(simulator, controller, planning, ticks=ticks, control_dt_s=control_dt_s, steps_per_control=steps)


def _timings(planner: Planner, name: str) -> np.ndarray:
    """A planner's own timing record [s] where it keeps one (`replan_durations_s`, ...), else empty."""
    return np.asarray(getattr(planner, name, []), dtype=float)


def _all_reached(status: np.ndarray, position: np.ndarray, goals: np.ndarray, tolerance_m: float) -> bool:
    if not np.all(np.isfinite(goals)):
        return bool(np.all(status == PlanStatus.REACHED))
    close = np.linalg.norm(position - goals, axis=1) <= tolerance_m
    return bool(np.all(close & (status == PlanStatus.REACHED)))
