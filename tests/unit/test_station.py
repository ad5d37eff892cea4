"""Station, flight phases and scheduler on a simulated clock (no sockets, planner inline)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.agents.backend import MotorMode
from gcs.agents.state_machine import Command, FlightState
from gcs.app.assembly import build, start_positions
from gcs.app.settings import ServerSettings, SwarmGroupConfig
from gcs.station.commands import OperatorCommand
from gcs.station.safety import formation, goal_rejection
from gcs.station.scheduler import FixedRateScheduler
from gcs.virtual_world.world_file import load_world

pytestmark = pytest.mark.unit


def _station(world: str = "empty", planner: str = "direct", count: int = 4):
    settings = ServerSettings(
        world=world, planner=planner, ui=False,
        swarm=[SwarmGroupConfig(count=count // 2, kind="physical"), SwarmGroupConfig(count=count - count // 2)],
    )
    return build(settings)


def _states(station) -> list[str]:
    return [FlightState(int(s)).label for s in station.flight.states]


def test_arm_takeoff_goal_land_on_the_simulated_clock() -> None:
    assembly = _station()
    station, scheduler = assembly.station, assembly.scheduler
    assert station.execute(OperatorCommand(Command.TAKEOFF)).error == "illegal_transition"
    assert station.execute(OperatorCommand(Command.ARM)).error is None
    assert station.execute(OperatorCommand(Command.TAKEOFF)).error is None
    scheduler.run_steps(500 * 5)
    assert _states(station) == ["hovering"] * 4
    assert np.allclose(station.telemetry.state.position[:, 2], 1.5, atol=0.15)
    goal = station.execute(OperatorCommand(Command.GOAL, goal_m=(-4.0, 0.0, 2.0)))
    assert goal.error is None and len(goal.accepted_ids) == 4
    scheduler.run_steps(500 * 12)
    assert _states(station) == ["hovering"] * 4
    goals = np.array([o.goal_m for o in goal.outcomes])
    assert np.allclose(station.telemetry.state.position, goals, atol=0.2)
    assert station.execute(OperatorCommand(Command.LAND, (0, 1))).error is None
    scheduler.run_steps(500 * 10)
    assert _states(station)[:2] == ["landed", "landed"]
    assert np.all(station.telemetry.on_ground[:2])
    assert station.execute(OperatorCommand(Command.DISARM, (0, 1))).error is None
    assert station.fleet.telemetry().motors_off[:2].all()


def test_estop_stops_motors_at_once_and_agents_fall() -> None:
    assembly = _station()
    station, scheduler = assembly.station, assembly.scheduler
    station.execute(OperatorCommand(Command.ARM))
    station.execute(OperatorCommand(Command.TAKEOFF))
    scheduler.run_steps(500 * 5)
    result = station.execute(OperatorCommand(Command.ESTOP, (1, 2)))
    assert result.error is None and result.accepted_ids == [1, 2]
    telemetry = station.fleet.telemetry()  # no tick in between: the e-stop acted inside execute
    assert telemetry.motors_off.tolist() == [False, True, True, False]
    assert np.all(np.isfinite(telemetry.motors_off_at_s[1:3]))
    scheduler.run_steps(500 * 2)
    assert station.telemetry.on_ground[1:3].all()
    assert not station.telemetry.on_ground[[0, 3]].any()
    assert np.all(station.telemetry.state.rotor_speeds[1:3] < 1e-6)  # spun down (motor lag)
    assert _states(station) == ["hovering", "estop", "estop", "hovering"]
    assert station.execute(OperatorCommand(Command.DISARM, (1,))).error is None


def test_goal_validation_reasons() -> None:
    world = load_world("forest")
    pillar = world.cylinders.center_xy_m[0]
    inside = goal_rejection(world, np.array([pillar[0], pillar[1], 1.0]), 0.1)
    assert inside is not None and "inside an obstacle" in inside
    outside = goal_rejection(world, np.array([25.0, 0.0, 1.5]), 0.1)
    assert outside is not None and "outside the geofence" in outside and "x above 10.0 m" in outside
    low = goal_rejection(world, np.array([-9.0, 0.0, 0.1]), 0.1)
    assert low is not None and "lowest goal height" in low
    assert goal_rejection(world, np.array([-9.0, 0.0, 1.5]), 0.1) is None


def test_unknown_agent_and_invalid_goal_results() -> None:
    station = _station().station
    assert station.execute(OperatorCommand(Command.ARM, (42,))).error == "unknown_agent"
    station.execute(OperatorCommand(Command.ARM))
    bad = station.execute(OperatorCommand(Command.GOAL, (0,), goal_m=(0.0, 0.0, 50.0)))
    assert bad.error == "invalid_goal" and "outside the geofence" in bad.message


def test_formation_and_start_grid() -> None:
    slots = formation(np.array([1.0, 2.0, 1.5]), 5, 1.0)
    assert slots.shape == (5, 3) and np.allclose(slots[:, 2], 1.5)
    gaps = np.linalg.norm(slots[:, None] - slots[None], axis=-1) + np.eye(5) * 9
    assert gaps.min() >= 1.0 - 1e-9
    world = load_world("forest")
    start = start_positions(world, 100, 1.0, 0.25, 0.0)
    assert start.shape == (100, 3)
    assert world.start_region is not None and world.start_region.contains(start).all()
    assert np.all(world.distance(start) > 0.5)


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_scheduler_interleaves_ticks_and_counts_overruns() -> None:
    clock = FakeClock()
    calls: list[tuple[str, float]] = []
    steps: list[int] = []
    scheduler = FixedRateScheduler(
        physics_hz=500, control_hz=50, planning_hz=10, clock=clock,
        on_physics=steps.append,
        on_control=lambda t: calls.append(("control", t)),
        on_planning=lambda t: calls.append(("planning", t)),
    )
    scheduler.start()
    clock.now += 0.1 - 1e-9  # 50 steps due (0 .. 49), run one control period per call
    scheduler.run_due()
    assert scheduler.steps == 10
    for _ in range(4):
        scheduler.run_due()
    assert scheduler.steps == 50 and sum(steps) == 50
    assert [name for name, _ in calls].count("control") == 5
    assert [name for name, _ in calls].count("planning") == 1
    assert scheduler.physics.overruns > 0  # the first steps ran ~100 ms after their deadline
    before = scheduler.control.overruns
    clock.now += 0.002
    scheduler.run_due()
    assert scheduler.control.overruns == before
    clock.now += 10.0  # a stall far beyond the catch-up window: skipped, counted, re-anchored
    for _ in range(30):
        scheduler.run_due()
    assert scheduler.physics.skipped > 4000
    assert scheduler.deadline(scheduler.steps) > clock.now - 0.01


def test_motor_modes_follow_states() -> None:
    station = _station().station
    station.execute(OperatorCommand(Command.ARM, (0,)))
    modes = station.flight.motor_modes()
    assert modes.tolist() == [MotorMode.IDLE, MotorMode.OFF, MotorMode.OFF, MotorMode.OFF]
