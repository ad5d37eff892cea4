"""Session recording through the real operator server: 30 s read back exactly, and kill -9 recovery."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.app.server import BackgroundServer
from gcs.app.settings import RecordingConfig, ServerSettings, SwarmGroupConfig
from gcs.recording import schemas
from gcs.recording.reader import read_session
from tests.integration.server_helpers import TOKEN, client, wait_for

pytestmark = pytest.mark.integration

SESSION_S = 30.0
"""Station time recorded through the server [s] (real time: the server runs on the wall clock)."""
RECORDED_DECIMALS_TOLERANCE = 6e-6
"""Recorded values are rounded to 1e-5: half of that plus float slack."""
MAX_CRASH_LOSS_S = 1.0
"""DESIGN §8: a crash loses at most the last second."""


class StateCapture:
    """A second station tap in the test: what the server had after every physics batch."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.position: list[np.ndarray] = []
        self.velocity: list[np.ndarray] = []
        self.quaternion: list[np.ndarray] = []

    def after_physics(self, station) -> None:
        state = station.fleet.telemetry().state
        self.t.append(station.time_s)
        self.position.append(state.position.copy())
        self.velocity.append(state.velocity.copy())
        self.quaternion.append(state.quaternion.copy())

    def after_control(self, station, time_s: float) -> None:
        pass


def test_thirty_seconds_through_the_server_read_back_exactly(tmp_path: Path) -> None:
    path = tmp_path / "session.mcap"
    settings = ServerSettings(
        rest_port=0, ui=False, token=TOKEN, planner="direct", world="forest",
        swarm=[SwarmGroupConfig(count=2, kind="physical"), SwarmGroupConfig(count=2)],
        recording=RecordingConfig(path=str(path)),
    )
    capture = StateCapture()
    with BackgroundServer(settings) as server, client(server.rest_url) as http:
        assert server.ctx is not None
        server.ctx.station.taps.append(capture)  # list append: atomic under the GIL, seen by the next tick
        assert http.post("/api/swarm/arm").status_code == 200
        assert http.post("/api/swarm/takeoff").status_code == 200
        wait_for(http, lambda s: all(a["state"] == "hovering" for a in s.values()), 20, "all hovering")
        assert http.post("/api/swarm/goal", json={"position_m": [-6.0, 0.0, 2.0]}).status_code == 200
        assert http.post("/api/agents/9/arm").status_code == 404  # a refused command is recorded too
        while http.get("/api/agents").json()["time_s"] < SESSION_S:
            time.sleep(0.2)
        health = http.get("/api/health").json()
        assert health["recording"]["ok"] and health["recording"]["dropped"] == 0, health["recording"]
    data = read_session(path)
    assert data.complete and not data.error
    series = data.states()
    assert series.t[-1] >= SESSION_S
    server_t = np.array(capture.t)
    rows = np.searchsorted(server_t, series.t)
    recorded = series.t >= server_t[0]  # the capture joined a few ticks after the start
    assert recorded.sum() > 0.95 * SESSION_S * settings.recording.state_rate_hz
    rows = rows[recorded]
    assert np.array_equal(server_t[rows], series.t[recorded]), "every recorded time is a time the server had"
    for name in ("position", "velocity", "quaternion"):
        had = np.array(getattr(capture, name))[rows]
        got = getattr(series, name)[recorded]
        error = np.abs(had - got).max()
        assert error <= RECORDED_DECIMALS_TOLERANCE, f"{name}: max error {error}"
    assert np.ptp(series.position[:, :, 2]) > 1.0  # it flew
    commands = data.payloads(schemas.COMMANDS)
    assert [c["command"]["command"] for c in commands] == ["arm", "takeoff", "goal", "arm"]
    assert all(c["source"] == "rest" for c in commands)
    assert commands[2]["result"]["error"] is None and len(commands[2]["result"]["outcomes"]) == 4
    assert commands[3]["result"]["error"] == "unknown_agent"
    kinds = {e["kind"] for e in data.payloads(schemas.EVENTS)}
    assert "transition" in kinds
    assert data.payloads(schemas.AGENTS)[-1]["ids"] == ["0", "1", "2", "3"]
    assert data.payloads(schemas.WORLD)[-1]["file"]["name"] == "forest"
    assert data.payloads(schemas.CONFIG)[-1]["planner"] == "direct"
    assert len(data.sample_times(schemas.REFERENCES)) >= SESSION_S * settings.rates.control_hz * 0.95


def test_kill_9_loses_at_most_one_second(tmp_path: Path) -> None:
    path = tmp_path / "crash.mcap"
    command = [
        sys.executable, "-m", "gcs.cli", "up", "--no-ui", "--port", "0", "--token", TOKEN, "--planner", "direct",
        "--physical", "0", "--virtual", "4", "--record", str(path),
    ]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        assert process.stdout is not None
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            match = re.search(r"REST API:\s+(http://\S+)/api", line)
            url = match.group(1) if match else None
        assert url is not None, "gcs up did not print its REST address"
        with client(url) as http:
            http.post("/api/swarm/arm").raise_for_status()
            http.post("/api/swarm/takeoff").raise_for_status()
            while http.get("/api/agents").json()["time_s"] < 4.5:
                time.sleep(0.1)
            killed_at_s = http.get("/api/agents").json()["time_s"]  # the server clock just before the kill
        process.send_signal(signal.SIGKILL)
        process.wait(10)
    finally:
        if process.poll() is None:
            process.kill()
    recovered = tmp_path / "recovered.mcap"
    done = subprocess.run([sys.executable, "-m", "gcs.cli", "recover", str(path), "--out", str(recovered)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "cut off" in done.stdout
    data = read_session(recovered)
    assert data.complete
    last_state_s = data.states().t[-1]
    loss_s = killed_at_s - last_state_s
    print(f"kill -9 after station time {killed_at_s:.3f} s; last recovered state {last_state_s:.3f} s")
    assert loss_s <= MAX_CRASH_LOSS_S
    assert [c["command"]["command"] for c in data.payloads(schemas.COMMANDS)] == ["arm", "takeoff"]
