"""Physical agents flown with attitude setpoints (SET_ATTITUDE_TARGET from our RPT output) in the server:
2 emulated PX4 vehicles (child process, MAVLink + mocap over loopback UDP), driven through the REST API."""

from __future__ import annotations

import os
import time

import pytest

from gcs.app.server import BackgroundServer
from gcs.app.settings import FlightConfig, ServerSettings, SwarmGroupConfig
from gcs.control.groups import ControllerGroups
from tests.integration.server_helpers import TOKEN, agents, arrival_errors_m, client, wait_for

pytestmark = pytest.mark.integration

PHYSICAL = (0, 1)
TAKEOFF_HEIGHT_M = 1.0
HOVER_TOLERANCE_M = 0.2
"""Height after take-off to the take-off height [m]: the flight's arrival tolerance (0.15 m) plus settling."""
ARRIVAL_TOLERANCE_M = 0.3
"""Measured (mocap) position to goal slot of a hovering physical agent [m], as for position setpoints
(test_physical_agents.py): the arrival tolerance (0.15 m) plus the twin's unmodelled effects while it settles."""
MAX_SPEED_AT_HOVER_M_S = 0.3
"""A diverging attitude loop oscillates at metres per second; a stable one hovers at a few cm/s."""


@pytest.fixture(scope="module")
def server():
    settings = ServerSettings.model_validate(
        {
            "rest_port": 0,
            "token": TOKEN,
            "world": "forest",
            "swarm": [SwarmGroupConfig(count=len(PHYSICAL), kind="physical", backend="mavlink")],
            "flight": FlightConfig(takeoff_height_m=TAKEOFF_HEIGHT_M),
            "recording": {"enabled": False},
            "ui": False,
            "physical": {"setpoints": "attitude", "emulator": {"physics_rate_hz": 250.0}},
        }
    )
    with BackgroundServer(settings, timeout_s=60.0) as running:
        yield running


def test_attitude_setpoints_fly_arm_takeoff_goal_land(server) -> None:
    print("load average:", os.getloadavg())
    controller = server.ctx.station.controller
    assert isinstance(controller, ControllerGroups)  # the physical agents fly the link-delay gains
    assert controller.configs[0].xy.eps == pytest.approx(0.4)  # type: ignore[attr-defined]
    with client(server.rest_url) as http:
        assert http.post("/api/swarm/arm").json()["ok"]
        assert http.post("/api/swarm/takeoff").json()["ok"]
        state = wait_for(http, lambda s: all(a["state"] == "hovering" for a in s.values()), 20, "all hovering")
        for i in PHYSICAL:
            assert state[i]["position_m"][2] == pytest.approx(TAKEOFF_HEIGHT_M, abs=HOVER_TOLERANCE_M), state[i]
        modes = http.get("/api/health").json()["backends"]["mavlink"]["modes"]
        assert modes == ["OFFBOARD"] * len(PHYSICAL), modes
        goal = [-6.5, 0.0, 1.2]
        response = http.post("/api/swarm/goal", json={"position_m": goal, "spacing_m": 1.0})
        assert response.status_code == 200 and response.json()["ok"], response.text
        state = wait_for(http, lambda s: all(a["state"] == "hovering" for a in s.values()), 30, "goals reached")
        errors = arrival_errors_m(state)
        print("arrival error when hovering [m]:", {i: round(e, 3) for i, e in errors.items()})
        assert set(errors) == set(PHYSICAL) and all(e < ARRIVAL_TOLERANCE_M for e in errors.values()), errors
        time.sleep(2.0)  # and they stay there: no growing oscillation
        state = agents(http)
        errors = arrival_errors_m(state)
        speeds = {i: round(state[i]["speed_m_s"], 3) for i in PHYSICAL}
        print("arrival error 2 s later [m]:", {i: round(e, 3) for i, e in errors.items()}, "speed [m/s]:", speeds)
        assert set(errors) == set(PHYSICAL) and all(e < ARRIVAL_TOLERANCE_M for e in errors.values()), errors
        assert all(v < MAX_SPEED_AT_HOVER_M_S for v in speeds.values()), speeds
        assert http.post("/api/swarm/land").json()["ok"]
        wait_for(http, lambda s: all(a["state"] == "landed" for a in s.values()), 20, "all landed")
    print("load average:", os.getloadavg())
