"""The headless scenario runner: world + agents + planner + controller on a simulated clock.

Three nested rates (DESIGN §6 data flow): the physics steps at `physics_hz` (500 Hz), the
controller runs at `control_hz` (50 Hz) on `planner.sample(t)` with its command held in
between, and the planner's `update` runs at `planning_hz` (10 Hz). No wall clock drives
the loop (it runs as fast as it computes); the wall time of each planner update is
measured for the metrics. Pure with respect to files: `run_scenario` returns a
`ScenarioRun`; `gcs.headless.scenario_report` turns it into the metrics JSON and the PNG.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gcs.control.registry import make_controller
from gcs.geometry import yaw_from_quat
from gcs.headless.scenario_file import PointMassSpec, ScenarioFile
from gcs.planning.base import PlanningInput, PlanStatus
from gcs.planning.registry import make_planner
from gcs.sim_agents.simulator import Simulator
from gcs.types import QuadState, TrajectorySample
from gcs.vehicle import load_vehicle
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world


class PointMassDynamics:
    """N ideal point masses tracking the reference (see `PointMassSpec`), for planner studies."""

    def __init__(self, start: np.ndarray, spec: PointMassSpec, dt: float) -> None:
        self.position = start.astype(float).copy()
        self.velocity = np.zeros_like(self.position)
        self.yaw = np.zeros(start.shape[0])
        self.spec, self.dt = spec, dt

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


class QuadrotorDynamics:
    """Our simulator (DESIGN §2) with a position controller (DESIGN §3) in the loop."""

    def __init__(self, spec: ScenarioFile, start: np.ndarray) -> None:
        vehicle = load_vehicle(spec.vehicle)
        state = QuadState.at_rest(start, rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)
        self.simulator = Simulator(vehicle, spec.count, rate_hz=spec.rates.physics_hz, seed=spec.seed,
                                   initial_state=state)  # fmt: skip
        self.controller = make_controller(spec.controller, self.simulator.params, spec.controller_config)
        self.control_dt = 1.0 / spec.rates.control_hz

    @property
    def position(self) -> np.ndarray:
        return self.simulator.state.position

    @property
    def velocity(self) -> np.ndarray:
        return self.simulator.state.velocity

    @property
    def yaw(self) -> np.ndarray:
        return yaw_from_quat(self.simulator.state.quaternion)

    def step(self, reference: TrajectorySample, steps: int) -> None:
        command = self.controller.compute(self.simulator.state, reference, self.control_dt)
        self.simulator.step(command, steps)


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
    starts, goals = spec.start_positions(), spec.goal_positions()
    n = spec.count
    radius_m = spec.collision_radius_m or load_vehicle(spec.vehicle).collision_radius_m
    radius = np.full(n, float(radius_m))
    planner = make_planner(spec.planner, world, spec.planner_config, count=n, seed=spec.seed)
    steps_per_control = max(1, round(spec.rates.physics_hz / spec.rates.control_hz))
    controls_per_plan = max(1, round(spec.rates.control_hz / spec.rates.planning_hz))
    control_dt = steps_per_control / spec.rates.physics_hz
    dynamics: PointMassDynamics | QuadrotorDynamics
    if spec.dynamics == "point_mass":
        dynamics = PointMassDynamics(starts, spec.point_mass, 1.0 / spec.rates.physics_hz)
    else:
        dynamics = QuadrotorDynamics(spec, starts)
    ticks = round(spec.duration_s / control_dt)
    positions, references, statuses, calls = [], [], [], []
    times = []
    last_messages: tuple[str, ...] = ("",) * n
    active = np.ones(n, dtype=bool)
    for tick in range(ticks):
        t = tick * control_dt
        position, velocity = dynamics.position.copy(), dynamics.velocity.copy()
        if tick % controls_per_plan == 0:
            inputs = PlanningInput(t, position, velocity, dynamics.yaw, goals, active, radius)
            call_began = time.perf_counter()
            update = planner.update(inputs)
            calls.append(time.perf_counter() - call_began)
            statuses.append(update.status.copy())
            last_messages = update.messages
            if progress is not None:
                progress(t)
            if spec.stop_when_all_reached and _all_reached(update.status, position, goals, spec.goal_tolerance_m):
                times.append(t)
                positions.append(position)
                references.append(planner.sample(t).position)
                break
        reference = planner.sample(t)
        times.append(t)
        positions.append(position)
        references.append(reference.position)
        dynamics.step(reference, steps_per_control)
    replan = np.asarray(getattr(planner, "replan_durations_s", []), dtype=float)
    replan_cpu = np.asarray(getattr(planner, "replan_cpu_s", []), dtype=float)
    sensing = np.asarray(getattr(planner, "sensing_durations_s", []), dtype=float)
    return ScenarioRun(
        spec=spec,
        world=world,
        t=np.array(times),
        position=np.stack(positions),
        reference=np.stack(references),
        goal=goals,
        radius=radius,
        status=np.stack(statuses),
        messages=tuple(last_messages),
        planner_call_s=np.array(calls),
        replan_s=replan,
        wall_s=time.perf_counter() - began,
        replan_cpu_s=replan_cpu,
        sensing_s=sensing,
    )


def _all_reached(status: np.ndarray, position: np.ndarray, goals: np.ndarray, tolerance_m: float) -> bool:
    if not np.all(np.isfinite(goals)):
        return bool(np.all(status == PlanStatus.REACHED))
    close = np.linalg.norm(position - goals, axis=1) <= tolerance_m
    return bool(np.all(close & (status == PlanStatus.REACHED)))
