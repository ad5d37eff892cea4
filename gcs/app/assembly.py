"""Build a station from settings: world, agents and their backends, planner, controller, scheduler.

Nothing here starts threads or sockets but the planner's child process (`gcs.app.server` adds
the REST API, the UI and the loops). The `Assembly` is a context manager: it owns what `build`
made that must be released (the planner process, the backends' links) and what the server
adds later (`Assembly.on_close`), and releases it in reverse order of creation, also when
start-up fails half way.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs.agents.backend import AgentBackend, Fleet
from gcs.agents.flight import FlightSettings
from gcs.agents.registry import AgentInfo, AgentRegistry
from gcs.agents.simulated import SimulatedBackend
from gcs.app.settings import ServerSettings
from gcs.control.base import Controller
from gcs.control.groups import ControllerGroups
from gcs.control.registry import make_controller
from gcs.control.rpt import hover_drag_coefficients
from gcs.mavlink_link.setpoints import ThrustScale
from gcs.observers.twins import TwinSet, build_twins
from gcs.physical.agents import PhysicalAgents, build_physical
from gcs.planning import registry as planner_registry
from gcs.planning.base import Planner
from gcs.planning.direct import DIRECT_PLANNER_NAME, DirectFallbackPlanner
from gcs.sim_agents import Simulator
from gcs.station.gil import GilHandOver
from gcs.station.planner_runner import InlinePlannerRunner, PlannerRunner, ProcessPlannerRunner
from gcs.station.scheduler import FixedRateScheduler
from gcs.station.station import Station
from gcs.types import QuadState
from gcs.vehicle import VehicleConfig, VehicleParams, load_vehicle
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world

logger = logging.getLogger(__name__)

PLANNER_HORIZON_S = 3.0
"""How far ahead the planner process tabulates the references [s]."""


@dataclass
class Assembly:
    """A station and the scheduler that drives it; a context manager that releases what it owns."""

    settings: ServerSettings
    world: World
    station: Station
    scheduler: FixedRateScheduler
    twins: TwinSet | None = None
    """Shadow twins of the physical agents (a station tap)."""
    physical: PhysicalAgents | None = None
    """The MAVLink agents' link, mocap and emulated rig; `start()` before the loops run."""
    resources: contextlib.ExitStack = field(default_factory=contextlib.ExitStack, repr=False)
    """What must be released, in reverse order of creation (`close`)."""

    def __enter__(self) -> Assembly:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    async def start(self) -> None:
        """Start what needs sockets and threads: the physical agents (waits for every vehicle)."""
        if self.physical is not None:
            await asyncio.to_thread(self.physical.start)

    def on_close(self, callback: Callable[[], Any]) -> None:
        """Release `callback` on close, before everything registered earlier (a stack)."""
        self.resources.callback(callback)

    def close(self) -> None:
        """Release everything, the last registered first (idempotent)."""
        self.resources.close()


def available_planners() -> list[str]:
    """Planner names: those of `gcs.planning.registry` plus the `direct` test planner."""
    names = planner_registry.available_planners()
    return names if DIRECT_PLANNER_NAME in names else [*names, DIRECT_PLANNER_NAME]


def make_planner_by_name(
    name: str, world_name: str, config: dict[str, Any] | None, count: int, seed: int, world: World | None = None
) -> Planner:
    """A planner `name` for `count` agents (module level, so a child process can call it with a partial)."""
    if name == DIRECT_PLANNER_NAME:
        return DirectFallbackPlanner(count)
    return planner_registry.make_planner(name, world or load_world(world_name), config, count=count, seed=seed)


def planner_factory(
    world: World, settings: ServerSettings, radius_m: np.ndarray, *, in_process: bool
) -> Callable[[str], PlannerRunner]:
    """name -> a runner with a new planner (ValueError for unknown names).

    Args:
        world: the loaded world (used inline; the child process reloads it by name).
        settings: server settings (planner config, seed).
        radius_m: the agents' collision radii (N,) [m]; the child process prepares its planner for
            them before it reports ready (`Planner.prepare`), so the first planning ticks are not missed.
        in_process: True for the inline runner, False for a child process.
    """
    count = len(radius_m)

    def make(name: str) -> PlannerRunner:
        if name not in available_planners():
            raise ValueError(f"unknown planner {name!r}; available: {', '.join(available_planners())}")
        config = settings.planner_config if name == settings.planner else None
        if in_process:
            return InlinePlannerRunner(make_planner_by_name(name, settings.world, config, count, settings.seed, world))
        maker = functools.partial(make_planner_by_name, name, settings.world, config, count, settings.seed)
        # References tabulated at half the control rate (interpolated in between), PLANNER_HORIZON_S ahead.
        return ProcessPlannerRunner(
            maker,
            control_dt_s=2.0 / settings.rates.control_hz,
            horizon_s=PLANNER_HORIZON_S,
            radius_m=np.array(radius_m, dtype=float),
        )

    return make


def start_positions(world: World, count: int, spacing_m: float, min_spacing_m: float, ground_z_m: float) -> np.ndarray:
    """A compact grid of `count` positions [m] on the ground in the world's start region (or around the origin)."""
    region = world.start_region
    low = region.min_m[:2] if region is not None else np.array([-5.0, -5.0])
    high = region.max_m[:2] if region is not None else np.array([5.0, 5.0])
    size = high - low
    spacing = spacing_m
    while True:
        cells = np.floor(size / spacing).astype(int)
        if cells.prod() >= count or spacing <= min_spacing_m:
            break
        spacing *= 0.95
    if cells.prod() < count:
        raise ValueError(f"{count} agents do not fit in the start region at {min_spacing_m:.2f} m spacing")
    ix, iy = np.meshgrid(np.arange(cells[0]), np.arange(cells[1]), indexing="ij")
    xy = low + spacing * (np.stack([ix.ravel(), iy.ravel()], axis=1) + 0.5)
    center = 0.5 * (low + high)
    order = np.argsort(np.linalg.norm(xy - center, axis=1), kind="stable")
    chosen = xy[np.sort(order[:count])]
    return np.column_stack([chosen, np.full(count, ground_z_m)])


@dataclass(frozen=True)
class Roster:
    """The agents of the settings' swarm groups, MAVLink agents first (each backend owns a contiguous block)."""

    agents: list[AgentInfo]
    configs: list[VehicleConfig]
    """The vehicle config of each agent, fleet order."""
    mavlink_count: int
    """How many agents (the first rows) fly over MAVLink."""

    @property
    def count(self) -> int:
        return len(self.agents)


def roster(settings: ServerSettings) -> Roster:
    """One `AgentInfo` and vehicle config per agent of `settings.swarm`."""
    vehicles: dict[str, VehicleConfig] = {}
    agents: list[AgentInfo] = []
    configs: list[VehicleConfig] = []
    for group in sorted(settings.swarm, key=lambda g: g.backend != "mavlink"):
        vehicle = vehicles.setdefault(group.vehicle, load_vehicle(group.vehicle))
        radius = group.collision_radius_m or vehicle.collision_radius_m
        prefix = "phys" if group.kind == "physical" else "virt"
        for _ in range(group.count):
            agent_id = len(agents)
            agents.append(
                AgentInfo(
                    agent_id=agent_id,
                    name=f"{prefix}-{agent_id}",
                    kind=group.kind,
                    vehicle=vehicle.name,
                    collision_radius_m=radius,
                    backend=group.backend,
                    stand_in=group.kind == "physical" and group.backend == "sim",
                )
            )
            configs.append(vehicle)
    return Roster(agents, configs, sum(agent.backend == "mavlink" for agent in agents))


def build_physical_agents(
    settings: ServerSettings, agents: Roster, positions_m: np.ndarray, clock: Callable[[], float]
) -> PhysicalAgents | None:
    """The MAVLink agents' link, mocap and (demo) emulated rig, or None without MAVLink agents (nothing started)."""
    n = agents.mavlink_count
    if not n:
        return None
    configs = agents.configs[:n]
    attitude = settings.physical.setpoints == "attitude"
    scale = ThrustScale(max_thrust_n=float(VehicleParams.from_configs(configs).max_thrust[0])) if attitude else None
    drag = hover_drag_coefficients(VehicleParams.from_configs(configs))
    return build_physical(settings.physical, n, positions_m[:n], scale, clock, drag)


def build_simulator(
    settings: ServerSettings, agents: Roster, positions_m: np.ndarray, ground_z_m: float
) -> Simulator | None:
    """The simulator of the agents that do not fly over MAVLink, or None if every agent does."""
    n = agents.mavlink_count
    if n == agents.count:
        return None
    return Simulator(
        agents.configs[n:],
        rate_hz=settings.rates.physics_hz,
        seed=settings.seed,
        initial_state=QuadState.at_rest(positions_m[n:]),
        ground_z_m=ground_z_m,
    )


def controller_factory(settings: ServerSettings, agents: Roster) -> Callable[[str], Controller]:
    """name -> the station's controller: one for every agent, or per block when physical agents need other gains.

    With `physical.setpoints: attitude`, the physical agents (the first rows) fly `physical.attitude_gains`
    (margin for the link's delay) and the virtual agents the ordinary gains.
    """
    params = VehicleParams.from_configs(agents.configs)
    n = agents.mavlink_count

    def make(name: str) -> Controller:
        config = settings.controller_config if name == settings.controller else None
        gains = settings.physical.attitude_gains.get(name)
        if not (n and settings.physical.setpoints == "attitude" and gains):
            return make_controller(name, params, config)
        groups = [(slice(0, n), make_controller(name, VehicleParams.from_configs(agents.configs[:n]), gains))]
        if n < agents.count:
            virtual_params = VehicleParams.from_configs(agents.configs[n:])
            groups.append((slice(n, agents.count), make_controller(name, virtual_params, config)))
        return ControllerGroups(groups)

    return make


def initial_planner(
    settings: ServerSettings, make_planner: Callable[[str], PlannerRunner]
) -> tuple[str, PlannerRunner]:
    """The configured planner's name and runner; an unavailable one falls back to `direct` with a warning."""
    try:
        return settings.planner, make_planner(settings.planner)
    except ValueError as error:
        if settings.planner == DIRECT_PLANNER_NAME:
            raise
        logger.warning("%s; using the obstacle-blind %r test fallback", error, DIRECT_PLANNER_NAME)
        return DIRECT_PLANNER_NAME, make_planner(DIRECT_PLANNER_NAME)


def flight_settings(settings: ServerSettings, ground_z_m: float) -> FlightSettings:
    """The flight state machine's settings from the server's `flight:` block."""
    flight = settings.flight
    return FlightSettings(
        takeoff_height_m=flight.takeoff_height_m,
        takeoff_speed_m_s=flight.takeoff_speed_m_s,
        landing_speed_m_s=flight.landing_speed_m_s,
        arrival_tolerance_m=flight.arrival_tolerance_m,
        settle_speed_m_s=flight.settle_speed_m_s,
        ground_z_m=ground_z_m,
    )


def build_scheduler(
    settings: ServerSettings, station: Station, clock: Callable[[], float], hand_over: GilHandOver | None
) -> FixedRateScheduler:
    """The fixed-rate scheduler that drives the station's physics, control and planning."""
    rates = settings.rates
    return FixedRateScheduler(
        physics_hz=rates.physics_hz,
        control_hz=rates.control_hz,
        planning_hz=rates.planning_hz,
        on_physics=station.physics,
        on_control=station.control,
        on_planning=station.planning,
        clock=clock,
        hand_over=hand_over,
    )


def build_twin_set(
    settings: ServerSettings, registry: AgentRegistry, agents: Roster, positions_m: np.ndarray, ground_z_m: float
) -> TwinSet:
    """Shadow twins of the physical agents (an empty set without physical agents)."""
    twins = settings.twins
    return build_twins(
        np.flatnonzero(registry.physical),
        agents.configs,
        QuadState.at_rest(positions_m),
        rate_hz=settings.rates.physics_hz,
        ground_z_m=ground_z_m,
        nominal=twins.nominal,
        resync_interval_s=twins.resync_interval_s,
        fitted=load_vehicle(twins.fitted_vehicle) if twins.fitted_vehicle else None,
    )


def build(
    settings: ServerSettings,
    clock: Callable[[], float] = time.monotonic,
    *,
    planner_process: bool = False,
    hand_over: GilHandOver | None = None,
) -> Assembly:
    """World, registry, backends, planner, controller, station, scheduler and twins from `settings`.

    What is built and must be released is released again if a later part fails.

    Args:
        settings: validated settings.
        clock: monotonic time source [s].
        planner_process: run the planner in a child process (the server) instead of inline (tests, headless).
        hand_over: the scheduler's GIL hand-over points (the server, where other threads wait for the GIL).
    """
    with contextlib.ExitStack() as resources:
        world = load_world(settings.world)
        ground_z = float(world.bounds.min_m[2])
        agents = roster(settings)
        registry = AgentRegistry(agents.agents)
        min_spacing = 2.0 * float(registry.radius_m.max()) + 0.05
        positions = start_positions(world, agents.count, settings.start_spacing_m, min_spacing, ground_z)
        physical = build_physical_agents(settings, agents, positions, clock)
        simulator = build_simulator(settings, agents, positions, ground_z)
        backends: list[AgentBackend] = [physical.backend] if physical is not None else []
        backends += [SimulatedBackend(simulator)] if simulator is not None else []
        fleet = Fleet(backends)
        resources.callback(fleet.close)
        make_planner = planner_factory(world, settings, registry.radius_m, in_process=not planner_process)
        planner_name, planner = initial_planner(settings, make_planner)
        station: Station | None = None
        # The station closes whichever planner it has then (an operator may swap it); before it exists, this one.
        resources.callback(lambda: station.close() if station is not None else planner.close())
        make_controller_named = controller_factory(settings, agents)
        station = Station(
            world=world,
            registry=registry,
            fleet=fleet,
            planner=planner,
            controller=make_controller_named(settings.controller),
            make_planner=make_planner,
            make_controller=make_controller_named,
            flight=flight_settings(settings, ground_z),
            control_dt=1.0 / settings.rates.control_hz,
            physics_dt=1.0 / settings.rates.physics_hz,
            planner_name=planner_name,
            controller_name=settings.controller,
            clock=clock,
            formation_spacing_m=settings.formation_spacing_m,
        )
        scheduler = build_scheduler(settings, station, clock, hand_over)
        if simulator is not None and not math.isclose(scheduler.dt, simulator.dt):
            raise ValueError("scheduler and simulator disagree on the physics step")
        twins = build_twin_set(settings, registry, agents, positions, ground_z)
        station.taps.append(twins)
        owned = resources.pop_all()
    return Assembly(
        settings=settings, world=world, station=station, scheduler=scheduler, twins=twins, physical=physical,
        resources=owned,
    )
