"""Identification manoeuvres through Station.execute on the simulated clock (planner inline)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.agents.state_machine import Command, FlightState
from gcs.app.assembly import build
from gcs.app.settings import ServerSettings, SwarmGroupConfig
from gcs.station.commands import OperatorCommand
from gcs.station.manoeuvres import FACTORIES, ManoeuvreRequest, manoeuvre_parameters

pytestmark = pytest.mark.unit

PHYSICS_HZ = 500


def _hovering(count: int = 2):
    settings = ServerSettings(
        world="empty", planner="direct", ui=False,
        swarm=[SwarmGroupConfig(count=1, kind="physical"), SwarmGroupConfig(count=count - 1)],
    )
    assembly = build(settings)
    station = assembly.station
    station.execute(OperatorCommand(Command.ARM))
    station.execute(OperatorCommand(Command.TAKEOFF))
    assembly.scheduler.run_steps(PHYSICS_HZ * 5)
    assert all(s == FlightState.HOVERING for s in station.flight.states)
    return assembly


def _manoeuvre(agents: tuple[int, ...] | None, name: str, **params: float) -> OperatorCommand:
    return OperatorCommand(Command.MANOEUVRE, agents, manoeuvre=ManoeuvreRequest(name, params))


def _state(station, agent: int) -> str:
    return FlightState(int(station.flight.states[station.registry.index_of(agent)])).label


def test_a_circle_is_flown_as_the_reference_and_ends_in_a_hover() -> None:
    assembly = _hovering()
    station, scheduler = assembly.station, assembly.scheduler
    near_the_fence = station.execute(_manoeuvre((0,), "circle", speed_m_s=0.8, radius_m=0.6, laps=1))
    assert near_the_fence.error == "bad_request" and "leaves the geofence" in near_the_fence.message
    station.execute(OperatorCommand(Command.GOAL, (0,), goal_m=(-7.0, 0.0, 1.5)))
    scheduler.run_steps(PHYSICS_HZ * 6)
    assert _state(station, 0) == "hovering"
    start = station.telemetry.state.position[0].copy()
    result = station.execute(_manoeuvre((0,), "circle", speed_m_s=0.8, radius_m=0.6, laps=1))
    assert result.error is None and result.accepted_ids == [0], result.message
    duration = station.manoeuvres.runs[0].manoeuvre.duration_s
    errors, distances = [], []
    for _ in range(int(duration / 0.5)):
        scheduler.run_steps(PHYSICS_HZ // 2)
        position = station.telemetry.state.position[0]
        errors.append(np.linalg.norm(station.reference.position[0] - position))
        distances.append(np.linalg.norm(position[:2] - start[:2]))
    assert _state(station, 0) == "mission" and _state(station, 1) == "hovering"
    assert max(distances) > 1.0  # the circle's diameter is 1.2 m
    assert max(errors) < 0.15, max(errors)
    scheduler.run_steps(PHYSICS_HZ * 2)
    assert _state(station, 0) == "hovering" and not station.manoeuvres.active.any()
    assert np.linalg.norm(station.telemetry.state.position[0] - start) < 0.15


def test_bad_manoeuvres_are_refused_with_the_reason() -> None:
    assembly = _hovering()
    station = assembly.station
    outside = station.execute(_manoeuvre((0,), "circle", speed_m_s=1.0, radius_m=80.0))
    assert outside.error == "bad_request" and "geofence" in outside.message
    unknown = station.execute(_manoeuvre((0,), "circle", speed=1.0))
    assert unknown.error == "bad_request" and "no parameter" in unknown.message
    name = station.execute(_manoeuvre((0,), "loop_the_loop"))
    assert name.error == "bad_request" and "unknown manoeuvre" in name.message
    pair = station.execute(_manoeuvre((0,), "stacked"))
    assert pair.error == "bad_request" and "two agents" in pair.message
    assert [_state(station, a) for a in (0, 1)] == ["hovering", "hovering"]
    station.execute(OperatorCommand(Command.LAND, (1,)))
    refused = station.execute(_manoeuvre((1,), "hover", duration_s=2.0))
    assert refused.error == "illegal_transition" and "cannot fly a manoeuvre" in refused.message


def test_estop_during_a_manoeuvre_and_a_stacked_pair() -> None:
    assembly = _hovering()
    station, scheduler = assembly.station, assembly.scheduler
    result = station.execute(_manoeuvre((0, 1), "stacked", separation_m=0.6, cross_m=0.6, crossings=2, cross_s=3.0))
    assert result.error is None, result.message
    scheduler.run_steps(PHYSICS_HZ * 3)
    assert station.manoeuvres.active.all()
    station.execute(OperatorCommand(Command.ESTOP, (1,)))
    assert _state(station, 1) == "estop" and station.fleet.telemetry().motors_off[1]
    scheduler.run_steps(PHYSICS_HZ // 10)
    assert not station.manoeuvres.active.any()
    assert _state(station, 0) == "hovering"  # the partner of a stopped agent hovers


def test_every_manoeuvre_lists_its_parameters() -> None:
    for name in FACTORIES:
        assert manoeuvre_parameters(name), name
