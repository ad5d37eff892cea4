"""The e-stop's fast lane from other threads: station lock, dispatcher and simulated backend (no sockets)."""

from __future__ import annotations

import asyncio
import threading
import time

import numpy as np
import pytest

from gcs.agents.simulated import SimulatedBackend
from gcs.agents.state_machine import Command, FlightState
from gcs.app.assembly import build
from gcs.app.settings import ServerSettings, SwarmGroupConfig
from gcs.station.commands import CommandDispatcher, CommandResult, OperatorCommand

pytestmark = pytest.mark.unit

WAIT_S = 30.0
"""Generous bound for a thread to reach a point [s] (only reached when something is broken)."""


def _flying(count: int = 4):
    settings = ServerSettings(
        world="empty", planner="direct", ui=False,
        swarm=[SwarmGroupConfig(count=count // 2, kind="physical"), SwarmGroupConfig(count=count - count // 2)],
    )
    assembly = build(settings)
    station = assembly.station
    station.execute(OperatorCommand(Command.ARM))
    station.execute(OperatorCommand(Command.TAKEOFF))
    assembly.scheduler.run_steps(500)
    assert not station.fleet.telemetry().motors_off.any()
    return assembly


def _states(station) -> list[str]:
    return [FlightState(int(s)).label for s in station.flight.states]


def _wait(condition, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.001)


def test_estop_turns_motors_off_while_a_tick_holds_the_station() -> None:
    """Motors first, without the station lock; the flight states once the running tick lets go."""
    station = _flying().station
    results: list[CommandResult] = []
    with station.lock:  # what a control or planning tick holds while it runs
        worker = threading.Thread(target=lambda: results.append(station.execute(OperatorCommand(Command.ESTOP))))
        worker.start()
        _wait(lambda: station.fleet.telemetry().motors_off.all(), "motors off while the station is locked")
        assert worker.is_alive() and not results, "the state change waits for the lock"
        assert "estop" not in _states(station)
    worker.join(WAIT_S)
    assert results and results[0].error is None and results[0].accepted_ids == station.registry.ids
    assert _states(station) == ["estop"] * 4


def test_other_commands_wait_for_the_station_lock() -> None:
    station = _flying().station
    results: list[CommandResult] = []
    with station.lock:
        worker = threading.Thread(target=lambda: results.append(station.execute(OperatorCommand(Command.LAND))))
        worker.start()
        worker.join(0.2)
        assert worker.is_alive() and not results
    worker.join(WAIT_S)
    assert results[0].error is None and _states(station) == ["landing"] * 4, _states(station)


def test_dispatcher_estop_runs_in_the_calling_thread_and_tells_listeners_on_the_loop() -> None:
    station = _flying().station
    dispatcher = CommandDispatcher(station)
    told: list[tuple[str, bool]] = []

    class Listener:
        def command_done(self, command: OperatorCommand, result: CommandResult) -> None:
            told.append((result.command, asyncio.get_running_loop() is loop))

        def selection_done(self, kind: str, name: str, error: str | None) -> None:
            pass

    dispatcher.listeners.append(Listener())
    loop = asyncio.new_event_loop()
    try:
        dispatcher.bind(loop)  # bound, not running: anything that needed the loop would wait
        future = dispatcher.submit_threadsafe(OperatorCommand(Command.ESTOP, (0, 1), source="ui"))
        assert future.done() and future.result().accepted_ids == [0, 1]
        assert station.fleet.telemetry().motors_off.tolist() == [True, True, False, False]
        assert dispatcher.history[-1].command == "estop"  # kept at once
        assert told == []  # the recorder hears of it on the loop
        land = dispatcher.submit_threadsafe(OperatorCommand(Command.LAND, (2,), source="ui"))
        assert not land.done()

        async def landed() -> CommandResult:
            return await asyncio.wrap_future(land)

        assert loop.run_until_complete(landed()).error is None
        assert told == [("estop", True), ("land", True)]
        assert _states(station)[:3] == ["estop", "estop", "landing"]
    finally:
        loop.close()


def test_motors_off_from_another_thread_acts_inside_a_physics_batch() -> None:
    """A long physics batch re-reads the motor flags every step: the rotors stop before the batch ends."""
    station = _flying(2).station
    backend = station.fleet.backends[0]
    assert isinstance(backend, SimulatedBackend)
    simulator = backend.simulator
    start_s, steps = simulator.time_s, 5_000
    batch = threading.Thread(target=backend.advance, args=(steps,))
    batch.start()
    _wait(lambda: simulator.time_s > start_s + 0.05, "the batch is running")
    backend.motors_off(np.ones(2, dtype=bool), time.monotonic())
    stopped_at_s = simulator.time_s
    assert batch.is_alive(), "motors_off must land inside the batch for this test to mean anything"
    batch.join(120.0)
    assert simulator.time_s == pytest.approx(start_s + steps * simulator.dt)
    assert stopped_at_s < simulator.time_s - 1.0
    assert np.all(simulator.state.rotor_speeds < 1e-6), "rotors still driven after motors_off"
