"""SessionTap on a station driven by the simulated clock: what it records, and a full disk."""

from __future__ import annotations

import datetime
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.agents.state_machine import Command
from gcs.app.assembly import build
from gcs.app.settings import ServerSettings, SwarmGroupConfig
from gcs.observers.recording_tap import SessionTap, session_path
from gcs.recording import schemas
from gcs.recording.reader import read_session
from gcs.recording.recorder import SessionRecorder
from gcs.station.commands import CommandDispatcher, OperatorCommand

pytestmark = pytest.mark.unit


def _assembly():
    return build(ServerSettings(world="empty", planner="direct", ui=False, swarm=[SwarmGroupConfig(count=3)]))


def _attach(station, tap: SessionTap) -> None:
    tap.start(station, {"world": "empty"})
    station.tap_every_steps = 5
    station.taps.append(tap)


def test_tap_records_states_on_a_100_hz_grid_events_and_commands(tmp_path: Path) -> None:
    assembly = _assembly()
    station, scheduler = assembly.station, assembly.scheduler
    tap = SessionTap(SessionRecorder(tmp_path / "s.mcap"))
    _attach(station, tap)
    dispatcher = CommandDispatcher(station)
    dispatcher.listeners.append(tap)
    tap.command_done(OperatorCommand(Command.ARM), station.execute(OperatorCommand(Command.ARM)))
    tap.command_done(OperatorCommand(Command.TAKEOFF), station.execute(OperatorCommand(Command.TAKEOFF)))
    scheduler.run_steps(500 * 3)
    tap.close()
    data = read_session(tmp_path / "s.mcap")
    states = data.states()
    assert np.allclose(np.diff(states.t), 0.01, atol=1e-9) and len(states.t) == 301
    assert [c["command"]["command"] for c in data.payloads(schemas.COMMANDS)] == ["arm", "takeoff"]
    transitions = [e for e in data.payloads(schemas.EVENTS) if e["kind"] == "transition"]
    assert transitions and transitions[-1]["data"]["to"] == ["hovering"] * 3
    assert len(data.sample_times(schemas.SETPOINTS)) == 150
    assert tap.health()["ok"] and tap.health()["dropped"] == 0


def test_the_writer_flushes_an_open_file_within_the_flush_interval(tmp_path: Path) -> None:
    """What the loop handed over is readable from the still-open file within one flush interval (kill -9 safe)."""
    assembly = _assembly()
    station, scheduler = assembly.station, assembly.scheduler
    flush_interval_s = 0.5
    tap = SessionTap(SessionRecorder(tmp_path / "s.mcap", flush_interval_s=flush_interval_s))
    _attach(station, tap)
    station.execute(OperatorCommand(Command.ARM))
    try:
        for _ in range(3):
            scheduler.run_steps(250)  # 0.5 s of station time, computed in much less wall time
            handed_over_s = station.time_s
            time.sleep(flush_interval_s)
            data = read_session(tmp_path / "s.mcap")
            assert not data.complete  # no footer yet: read as a crash would leave it
            assert data.states().t[-1] == pytest.approx(handed_over_s, abs=1e-9)
            assert len(data.sample_times(schemas.SETPOINTS)) == round(handed_over_s * 50)
        health = tap.health()
        assert health["loop_cpu_s"] > 0 and health["writer_cpu_s"] > 0 and health["backlog"] == 0
    finally:
        tap.close()


def test_a_full_disk_is_reported_in_health_and_the_loop_keeps_running() -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full on this system")
    assembly = _assembly()
    station, scheduler = assembly.station, assembly.scheduler
    tap = SessionTap(SessionRecorder("/dev/full", flush_interval_s=0.01))
    _attach(station, tap)
    deadline = time.monotonic() + 10
    while tap.health()["ok"] and time.monotonic() < deadline:
        scheduler.run_steps(50)  # the control loop goes on whatever the writer does
    health = tap.health()
    assert not health["ok"] and "No space" in health["error"], health
    before = station.time_s
    scheduler.run_steps(500)
    assert station.time_s == pytest.approx(before + 1.0)
    tap.close()


def test_session_paths_do_not_collide(tmp_path: Path) -> None:
    now = datetime.datetime(2026, 12, 13, 10, 0, 0, tzinfo=datetime.UTC)
    first = session_path(tmp_path, now)
    assert first.name == "2026-12-13T10-00-00Z.mcap"
    first.write_bytes(b"")
    assert session_path(tmp_path, now).name == "2026-12-13T10-00-00Z-1.mcap"
