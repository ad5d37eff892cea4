"""Manoeuvres and shadow twins through the real server (uvicorn, REST), and the gap tool on its recording."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import pytest

from gcs.app.server import BackgroundServer
from gcs.app.settings import RecordingConfig, ServerSettings, SwarmGroupConfig
from tests.integration.server_helpers import agents, client, wait_for

pytestmark = pytest.mark.integration

HIDDEN = 0
"""A physical stand-in flying nuswarm_physical (rotor drag, thrust loss): its nominal twin drifts from it."""
VIRTUAL = 1
START_M = (-6.0, 0.0, 1.5)
CIRCLE = {"speed_m_s": 1.0, "radius_m": 0.8, "laps": 2}


def _twin_gap(http, agent: int) -> dict:
    body = http.get("/api/twins").json()
    nominal = next(t for t in body["twins"] if t["name"] == "nominal")
    return next(a for a in nominal["agents"] if a["id"] == agent)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp("session") / "manoeuvres.mcap"
    settings = ServerSettings(
        rest_port=0, ui=False, token="t", world="empty", planner="direct",
        swarm=[SwarmGroupConfig(count=1, kind="physical", vehicle="nuswarm_physical"),
               SwarmGroupConfig(count=2, kind="virtual")],
        recording=RecordingConfig(path=str(path)),
    )
    with BackgroundServer(settings, timeout_s=60.0) as server, client(server.rest_url, "t") as http:
        results = _fly(http)
    return path, results


def _fly(http) -> dict:
    results: dict = {}
    assert http.post("/api/swarm/arm").status_code == 200
    time.sleep(0.2)
    results["ground_gap"] = _twin_gap(http, HIDDEN)
    assert http.post("/api/swarm/takeoff").status_code == 200
    wait_for(http, lambda s: all(a["state"] == "hovering" for a in s.values()), 30, "hovering")
    too_big = http.post(f"/api/agents/{HIDDEN}/manoeuvre", json={"name": "circle", "params": {"radius_m": 50.0,
                                                                                            "speed_m_s": 1.0}})
    results["outside"] = (too_big.status_code, too_big.json()["reason"])
    unknown = http.post(f"/api/agents/{HIDDEN}/manoeuvre", json={"name": "barrel_roll"})
    results["unknown"] = (unknown.status_code, unknown.json()["reason"])
    for agent, goal in ((HIDDEN, START_M), (VIRTUAL, (START_M[0], 2.0, START_M[2]))):
        assert http.post(f"/api/agents/{agent}/goal", json={"position_m": goal}).status_code == 200
    wait_for(http, lambda s: s[HIDDEN]["state"] == "hovering" and s[VIRTUAL]["state"] == "hovering"
             and math.dist(s[HIDDEN]["position_m"], START_M) < 0.3, 30, "at the start points")
    response = http.post("/api/swarm/manoeuvre", json={"name": "circle", "params": CIRCLE,
                                                        "agents": [HIDDEN, VIRTUAL]})
    assert response.status_code == 200, response.text
    listed = http.get("/api/manoeuvres").json()
    results["active"] = listed["active"]
    errors, spread, gaps = [], [], []
    deadline = time.monotonic() + 6.0
    while time.monotonic() < deadline:
        state = agents(http)
        errors.append(state[HIDDEN]["tracking_error_m"])
        spread.append(math.dist(state[HIDDEN]["position_m"][:2], START_M[:2]))
        gaps.append(_twin_gap(http, HIDDEN)["peak_gap_m"])
        time.sleep(0.1)
    results.update(max_error=max(errors), max_spread=max(spread), max_gap=max(gaps),
                   states=(state[HIDDEN]["state"], state[VIRTUAL]["state"]))
    stop = http.post(f"/api/agents/{VIRTUAL}/estop")
    results["estop"] = (stop.status_code, agents(http)[VIRTUAL]["state"], agents(http)[VIRTUAL]["motors_off"])
    results["done"] = wait_for(http, lambda s: s[HIDDEN]["state"] == "hovering", 30, "the circle to end")[HIDDEN]
    assert http.post(f"/api/agents/{HIDDEN}/land").status_code == 200
    wait_for(http, lambda s: s[HIDDEN]["state"] == "landed", 30, "landed")
    return results


def test_rest_manoeuvre_is_flown_with_estop_and_bad_ones_are_422(session) -> None:
    _, r = session
    assert r["outside"][0] == 422 and "geofence" in r["outside"][1]
    assert r["unknown"][0] == 422 and "circle" in r["unknown"][1]
    assert r["active"] and sorted(r["active"][0]["agents"]) == [HIDDEN, VIRTUAL]
    assert r["states"] == ("mission", "mission")
    assert r["max_spread"] > 1.0  # on the 1.6 m circle, not holding the start point
    assert r["max_error"] < 0.3, r["max_error"]
    assert r["estop"] == (200, "estop", True)
    assert math.dist(r["done"]["position_m"], START_M) < 0.3  # ends in a hover at its start point


def test_twin_gap_is_zero_on_the_ground_and_grows_in_flight(session) -> None:
    _, r = session
    assert r["ground_gap"]["gap_m"] == 0.0 and not r["ground_gap"]["flying"]  # held at the agent's state
    assert r["max_gap"] > 0.02, r["max_gap"]


def test_gap_tool_diagnoses_the_recorded_session(session, tmp_path) -> None:
    path, _ = session
    out = tmp_path / "gap.json"
    command = [sys.executable, "-m", "gcs.cli", "gap", "diagnose", str(path), "--holdout", str(path),
               "--agent", str(HIDDEN), "--vehicle", "configs/vehicles/nuswarm.yaml", "--json", str(out)]
    run = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    diagnosis = json.loads(out.read_text())
    assert diagnosis["gap"]["holdout"]["before"] > 0.0
    assert {s["effect"] for s in diagnosis["selected"]} & {"rotor_drag", "thrust_scale"}, diagnosis["selected"]
