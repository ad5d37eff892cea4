"""The operator server on loopback: real uvicorn (REST) and real viser, driven through HTTP."""

from __future__ import annotations

import math
import time

import httpx
import pytest

from gcs.app.server import BackgroundServer
from gcs.app.settings import ServerSettings, SwarmGroupConfig
from tests.integration.server_helpers import TOKEN, agents, client, free_port, wait_for

pytestmark = pytest.mark.integration

FLIGHT_AGENT = 7
JSON = {"content-type": "application/json"}


@pytest.fixture(scope="module")
def server():
    settings = ServerSettings(
        rest_port=0,
        viser_port=free_port(),
        token=TOKEN,
        world="forest",
        swarm=[SwarmGroupConfig(count=4, kind="physical"), SwarmGroupConfig(count=4, kind="virtual")],
    )
    with BackgroundServer(settings, timeout_s=90.0) as running:
        yield running


@pytest.fixture
def http(server):
    with client(server.rest_url) as c:
        yield c


def test_viser_page_and_openapi_are_served(server, http) -> None:
    page = httpx.get(server.ui_url, timeout=10.0)
    assert page.status_code == 200 and "<html" in page.text.lower()
    spec = http.get("/openapi.json").json()
    for path in ("/api/agents", "/api/world", "/api/health", "/api/swarm/estop", "/api/agents/{agent_id}/goal"):
        assert path in spec["paths"]
    assert server.rest_url.startswith("http://127.0.0.1:")


def test_arm_takeoff_goal_land_through_rest(http) -> None:
    a = FLIGHT_AGENT
    assert http.post(f"/api/agents/{a}/arm").status_code == 200
    response = http.post(f"/api/agents/{a}/takeoff")
    assert response.status_code == 200 and response.json()["results"][0]["state"] == "taking_off"
    wait_for(http, lambda s: s[a]["state"] == "hovering", 30, "hovering after take-off")
    start = agents(http)[a]["position_m"]
    assert start[2] == pytest.approx(1.5, abs=0.2)
    goal = [start[0] + 1.5, start[1], 1.8]
    response = http.post(f"/api/agents/{a}/goal", json={"position_m": goal})
    assert response.status_code == 200, response.text
    wait_for(http, lambda s: s[a]["state"] == "mission", 5, "mission")
    state = wait_for(http, lambda s: s[a]["state"] == "hovering", 60, "goal reached")
    assert math.dist(state[a]["position_m"], goal) < 0.3
    assert http.post(f"/api/agents/{a}/land").status_code == 200
    state = wait_for(http, lambda s: s[a]["state"] == "landed", 30, "landed")
    assert state[a]["on_ground"] and state[a]["position_m"][2] < 0.05
    assert http.post(f"/api/agents/{a}/disarm").status_code == 200
    assert agents(http)[a]["motors_off"]


def _estop_and_check(http: httpx.Client, agent: int, from_state: str) -> None:
    assert agents(http)[agent]["state"] == from_state
    response = http.post(f"/api/agents/{agent}/estop")
    assert response.status_code == 200, response.text
    body = response.json()
    after = agents(http)[agent]
    assert after["state"] == "estop" and after["motors_off"], (from_state, after)
    assert after["motors_off_at_s"] - body["received_at_s"] < 0.05


def test_estop_from_every_state(http) -> None:
    _estop_and_check(http, 0, "disarmed")
    http.post("/api/swarm/arm", json={"agents": [1, 2, 3, 4, 5, 6]})
    _estop_and_check(http, 1, "armed")
    http.post("/api/swarm/takeoff", json={"agents": [2, 3, 4, 5, 6]})
    _estop_and_check(http, 2, "taking_off")
    wait_for(http, lambda s: all(s[i]["state"] == "hovering" for i in (3, 4, 5, 6)), 30, "hovering")
    _estop_and_check(http, 3, "hovering")
    here = agents(http)[4]["position_m"]
    assert http.post("/api/agents/4/goal", json={"position_m": [here[0] + 1.0, here[1], 1.5]}).status_code == 200
    _estop_and_check(http, 4, "mission")
    http.post("/api/agents/5/land")
    _estop_and_check(http, 5, "landing")
    http.post("/api/agents/6/land")
    wait_for(http, lambda s: s[6]["state"] == "landed", 30, "agent 6 landed")
    _estop_and_check(http, 6, "landed")
    # Stopped agents fall and, once on the ground, can be disarmed (cleared) again.
    wait_for(http, lambda s: all(s[i]["on_ground"] for i in range(7)), 10, "stopped agents on the ground")
    response = http.post("/api/swarm/disarm", json={"agents": list(range(7))})
    assert response.status_code == 200 and response.json()["ok"]


def test_illegal_transitions_are_409_with_reason(http) -> None:
    response = http.post("/api/agents/0/takeoff")
    assert response.status_code == 409
    assert response.json()["reason"] == "cannot take off: agent 0 is disarmed (arm it first)"
    assert http.post("/api/agents/0/land").status_code == 409
    assert http.post("/api/agents/0/goal", json={"position_m": [-8.0, 0.0, 1.5]}).status_code == 409
    response = http.post("/api/swarm/takeoff", json={"agents": [0, 1]})
    assert response.status_code == 409
    assert [r["accepted"] for r in response.json()["results"]] == [False, False]


def test_bad_requests_are_422_with_reason(http) -> None:
    missing = http.post("/api/agents/0/goal", json={})
    assert missing.status_code == 422 and "position_m" in missing.json()["reason"]
    short = http.post("/api/agents/0/goal", json={"position_m": [1.0, 2.0]})
    assert short.status_code == 422 and short.json()["reason"]
    nan = http.post("/api/swarm/goal", content=b"{\"position_m\": [1, 2, NaN]}", headers=JSON)
    assert nan.status_code == 422
    extra = http.post("/api/swarm/arm", json={"agents": [0], "bogus": 1})
    assert extra.status_code == 422 and "bogus" in extra.json()["reason"]
    outside = http.post("/api/swarm/goal", json={"position_m": [50.0, 0.0, 1.5]})
    assert outside.status_code == 422 and "outside the geofence" in outside.json()["reason"]
    world = http.get("/api/world").json()
    pillar = next(o for o in world["obstacles"] if o["kind"] == "cylinder")
    inside = http.post("/api/agents/0/goal", json={"position_m": [pillar["center_m"][0], pillar["center_m"][1], 1.0]})
    assert inside.status_code == 422 and "inside an obstacle" in inside.json()["reason"]
    assert http.put("/api/planner", json={"name": "bogus"}).status_code == 422


def test_unknown_agent_is_404(http) -> None:
    assert http.get("/api/agents/999").status_code == 404
    response = http.post("/api/agents/999/arm")
    assert response.status_code == 404 and "unknown agent 999" in response.json()["reason"]
    assert http.post("/api/swarm/arm", json={"agents": [0, 999]}).status_code == 404


def test_control_needs_the_token_reads_do_not(server) -> None:
    with client(server.rest_url, token=None) as anonymous:
        assert anonymous.get("/api/agents").status_code == 200
        assert anonymous.get("/api/health").status_code == 200
        response = anonymous.post("/api/swarm/estop")
        assert response.status_code == 401 and "Bearer" in response.json()["reason"]
        assert anonymous.put("/api/controller", json={"name": "pd"}).status_code == 401
    with client(server.rest_url, token="wrong") as wrong:
        assert wrong.post("/api/agents/0/arm").status_code == 401


def test_health_reports_loops_and_cpu(http) -> None:
    health = http.get("/api/health").json()
    loops = {loop["name"]: loop for loop in health["loops"]}
    assert set(loops) == {"physics", "control", "planning", "ui"}
    assert loops["physics"]["target_hz"] == 500 and loops["physics"]["achieved_hz"] > 400
    assert loops["control"]["achieved_hz"] > 40 and loops["ui"]["target_hz"] >= 20
    assert loops["ui"]["achieved_hz"] > 10  # sanity only: the test process shares the CPU and the GIL
    assert health["cpu_percent"] >= 0 and health["planner"] == "pipeline"


def test_planner_and_controller_selection(http) -> None:
    assert "pipeline" in http.get("/api/planner").json()["available"]
    response = http.put("/api/controller", json={"name": "pd"})
    assert response.status_code == 200 and response.json()["current"] == "pd"
    assert http.put("/api/controller", json={"name": "rpt"}).json()["current"] == "rpt"
    assert http.put("/api/planner", json={"name": "direct"}).json()["current"] == "direct"
    assert http.put("/api/planner", json={"name": "pipeline"}).json()["current"] == "pipeline"


def test_planner_swap_does_not_stall_the_loops(http) -> None:
    """A new planner process takes a second or more to start; the loops must keep running meanwhile."""

    def physics_skipped() -> int:
        loops = {loop["name"]: loop for loop in http.get("/api/health").json()["loops"]}
        return int(loops["physics"]["skipped"])

    before = physics_skipped()
    began = time.monotonic()
    response = http.put("/api/planner", json={"name": "olfati_saber"})
    took_s = time.monotonic() - began
    skipped_s = (physics_skipped() - before) / 500.0  # physics periods the loop missed outright
    assert response.status_code == 200 and response.json()["current"] == "olfati_saber"
    try:
        # Built on the server loop (before the fix) the loops stood still for the whole start,
        # less the 0.25 s they catch up: 0.9 s of 1.2 s skipped on a quiet machine.
        assert skipped_s <= 0.5 * took_s, f"{skipped_s:.2f} s of physics skipped during a {took_s:.2f} s swap"
    finally:
        assert http.put("/api/planner", json={"name": "pipeline"}).json()["current"] == "pipeline"
