"""Build a station from settings: world, agents and their backends, planner, controller, scheduler.

Nothing here starts threads or sockets; `gcs.app.server` adds the REST API, the UI and the loop.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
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
from gcs.mavlink_link.setpoints import ThrustScale
from gcs.observers.twins import TwinSet, build_twins
from gcs.physical.agents import PhysicalAgents, build_physical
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


@dataclass
class Assembly:
    """A station and the scheduler that drives it."""

    settings: ServerSettings
    world: World
    station: Station
    scheduler: FixedRateScheduler
    twins: TwinSet | None = None
    """Shadow twins of the physical agents (a station tap)."""
    physical: PhysicalAgents | None = None
    """The MAVLink agents' link, mocap and emulated rig; `physical.start()` before the loops run."""


def available_planners() -> list[str]:
    """Planner names: those of `gcs.planning.registry` (when present) plus the `direct` test fallback."""
    try:
        from gcs.planning import registry
    except ImportError:
        return [DIRECT_PLANNER_NAME]
    names = list(getattr(registry, "available_planners", lambda: [])())
    return [*names, DIRECT_PLANNER_NAME] if DIRECT_PLANNER_NAME not in names else names


def make_planner_by_name(
    name: str, world_name: str, config: dict[str, Any] | None, count: int, seed: int, world: World | None = None
) -> Planner:
    """A planner `name` for `count` agents (module level, so a child process can call it with a partial)."""
    if name == DIRECT_PLANNER_NAME:
        return DirectFallbackPlanner(count)
    try:
        from gcs.planning.registry import make_planner
    except ImportError:
        raise ValueError(
            f"planner {name!r} is not available (gcs.planning.registry is not installed); "
            f"available: {DIRECT_PLANNER_NAME}"
        ) from None
    planner: Planner = make_planner(name, world or load_world(world_name), config, count=count, seed=seed)
    return planner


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
        # References tabulated at half the control rate (interpolated in between), 3 s ahead.
        return ProcessPlannerRunner(
            maker, control_dt_s=2.0 / settings.rates.control_hz, horizon_s=3.0, radius_m=np.array(radius_m, dtype=float)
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


def build(
    settings: ServerSettings,
    clock: Callable[[], float] = time.monotonic,
    *,
    planner_process: bool = False,
    hand_over: GilHandOver | None = None,
) -> Assembly:
    """World, registry, simulated backend(s), planner, controller, station and scheduler from `settings`.

    Args:
        settings: validated settings.
        clock: monotonic time source [s].
        planner_process: run the planner in a child process (the server) instead of inline (tests, headless).
        hand_over: the scheduler's GIL hand-over points (the server, where other threads wait for the GIL).
    """
    world = load_world(settings.world)
    ground_z = float(world.bounds.min_m[2])
    vehicles: dict[str, VehicleConfig] = {}
    agents: list[AgentInfo] = []
    configs: list[VehicleConfig] = []
    # MAVLink agents first: every backend owns a contiguous block of the fleet.
    for group in sorted(settings.swarm, key=lambda g: g.backend != "mavlink"):
        vehicle = vehicles.setdefault(group.vehicle, load_vehicle(group.vehicle))
        radius = group.collision_radius_m or vehicle.collision_radius_m
        for _ in range(group.count):
            agent_id = len(agents)
            prefix = "phys" if group.kind == "physical" else "virt"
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
    registry = AgentRegistry(agents)
    radius_max = float(registry.radius_m.max())
    positions = start_positions(world, len(agents), settings.start_spacing_m, 2.0 * radius_max + 0.05, ground_z)
    params = VehicleParams.from_configs(configs)
    backends: list[AgentBackend] = []
    physical: PhysicalAgents | None = None
    n_mavlink = sum(agent.backend == "mavlink" for agent in agents)
    if n_mavlink:
        attitude = settings.physical.setpoints == "attitude"
        scale = ThrustScale(max_thrust_n=float(params.max_thrust[0])) if attitude else None
        drag = np.array([config.hover_drag_coefficient_1_s for config in configs[:n_mavlink]])
        physical = build_physical(settings.physical, n_mavlink, positions[:n_mavlink], scale, clock, drag)
        backends.append(physical.backend)
    simulator = None
    if n_mavlink < len(agents):
        simulator = Simulator(
            configs[n_mavlink:],
            rate_hz=settings.rates.physics_hz,
            seed=settings.seed,
            initial_state=QuadState.at_rest(positions[n_mavlink:]),
            ground_z_m=ground_z,
        )
        backends.append(SimulatedBackend(simulator))
    fleet = Fleet(backends)

    def controller(name: str) -> Controller:
        config = settings.controller_config if name == settings.controller else None
        gains = settings.physical.attitude_gains.get(name)
        if not (n_mavlink and settings.physical.setpoints == "attitude" and gains):
            return make_controller(name, params, config)
        # Physical agents (the first n_mavlink rows) get gains with margin for the link's delay.
        physical_params = VehicleParams.from_configs(configs[:n_mavlink])
        groups = [(slice(0, n_mavlink), make_controller(name, physical_params, gains))]
        if n_mavlink < len(agents):
            virtual_params = VehicleParams.from_configs(configs[n_mavlink:])
            groups.append((slice(n_mavlink, len(agents)), make_controller(name, virtual_params, config)))
        return ControllerGroups(groups)

    make_planner = planner_factory(world, settings, registry.radius_m, in_process=not planner_process)
    planner_name = settings.planner
    try:
        planner = make_planner(planner_name)
    except ValueError as error:
        if planner_name == DIRECT_PLANNER_NAME:
            raise
        logger.warning("%s; using the obstacle-blind %r test fallback", error, DIRECT_PLANNER_NAME)
        planner_name, planner = DIRECT_PLANNER_NAME, make_planner(DIRECT_PLANNER_NAME)
    rates = settings.rates
    flight = settings.flight
    station = Station(
        world=world,
        registry=registry,
        fleet=fleet,
        planner=planner,
        controller=controller(settings.controller),
        make_planner=make_planner,
        make_controller=controller,
        flight=FlightSettings(
            takeoff_height_m=flight.takeoff_height_m,
            takeoff_speed_m_s=flight.takeoff_speed_m_s,
            landing_speed_m_s=flight.landing_speed_m_s,
            arrival_tolerance_m=flight.arrival_tolerance_m,
            settle_speed_m_s=flight.settle_speed_m_s,
            ground_z_m=ground_z,
        ),
        control_dt=1.0 / rates.control_hz,
        physics_dt=1.0 / rates.physics_hz,
        planner_name=planner_name,
        controller_name=settings.controller,
        clock=clock,
        formation_spacing_m=settings.formation_spacing_m,
    )
    scheduler = FixedRateScheduler(
        physics_hz=rates.physics_hz,
        control_hz=rates.control_hz,
        planning_hz=rates.planning_hz,
        on_physics=station.physics,
        on_control=station.control,
        on_planning=station.planning,
        clock=clock,
        hand_over=hand_over,
    )
    if simulator is not None and not math.isclose(scheduler.dt, simulator.dt):
        raise ValueError("scheduler and simulator disagree on the physics step")
    twin_settings = settings.twins
    twins = build_twins(
        np.flatnonzero(registry.physical), configs, QuadState.at_rest(positions), rate_hz=rates.physics_hz,
        ground_z_m=ground_z, nominal=twin_settings.nominal, resync_interval_s=twin_settings.resync_interval_s,
        fitted=load_vehicle(twin_settings.fitted_vehicle) if twin_settings.fitted_vehicle else None,
    )
    station.taps.append(twins)
    return Assembly(
        settings=settings, world=world, station=station, scheduler=scheduler, twins=twins, physical=physical
    )
