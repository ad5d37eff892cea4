"""Physical agents in the server: 3 emulated PX4 vehicles (child process, MAVLink + mocap over loopback
UDP) and 3 virtual agents, driven through the real REST API."""

from __future__ import annotations

import random
import socket
import time

import pytest

from gcs.app.server import BackgroundServer
from gcs.app.settings import FlightConfig, ServerSettings, SwarmGroupConfig
from gcs.mavlink_link.protocol import MAV, new_codec, pack
from gcs.physical.agents import PhysicalAgents
from tests.integration.server_helpers import TOKEN, agents, arrival_errors_m, client, free_port, wait_for

pytestmark = pytest.mark.integration

PHYSICAL = (0, 1, 2)
VIRTUAL = (3, 4, 5)
ESTOP_ACK_LIMIT_S = 0.1
LINK_LOST_LIMIT_S = 3.0
VIRTUAL_ARRIVAL_TOLERANCE_M = 0.05
PHYSICAL_ARRIVAL_TOLERANCE_M = 0.3
"""Measured (mocap) position to goal slot of a hovering physical agent [m]: the flight's arrival tolerance
(0.15 m) plus what the emulated vehicle's unmodelled effects (extra drag, thrust loss, latency; PX4's
velocity integrator) add while it settles."""
FAILSAFE_SHOWN_LIMIT_S = 4.0
"""Uplink cut -> failsafe in the agent's status: COM_OF_LOSS_T (1 s) + the next 1 Hz heartbeat + polling."""


@pytest.fixture(scope="module")
def server():
    settings = ServerSettings.model_validate(
        {
            "rest_port": 0,
            "token": TOKEN,
            "world": "forest",
            "swarm": [
                SwarmGroupConfig(count=3, kind="physical", backend="mavlink"),
                SwarmGroupConfig(count=3, kind="virtual"),
            ],
            "flight": FlightConfig(takeoff_height_m=1.0),
            "recording": {"enabled": False},
            "ui": True,  # the operator UI runs: the tests read what it shows
            "viser_port": free_port(),
            # The rig shares CI's two cores with the server, its planner and pytest: 250 Hz physics halves its CPU.
            "physical": {"emulator": {"physics_rate_hz": 250.0}},
        }
    )
    with BackgroundServer(settings, timeout_s=60.0) as running:
        yield running


@pytest.fixture
def http(server):
    with client(server.rest_url) as c:
        yield c


def physical_of(server) -> PhysicalAgents:
    physical = server.ctx.assembly.physical
    assert physical is not None and physical.rig is not None
    return physical


def ui_of(server):
    """The running OperatorUi (its render loop is the server's UI loop)."""
    return server.ctx.ui_loop.work.__self__


def arm_if_disarmed(http, ids) -> None:
    """The module's server is shared: an earlier test may have left agents landed (armed) or disarmed."""
    disarmed = [i for i, a in agents(http).items() if i in ids and a["state"] == "disarmed"]
    if disarmed:
        assert http.post("/api/swarm/arm", json={"agents": disarmed}).status_code == 200


def take_off_alone(http, agent: int) -> None:
    """Arm if needed, take off one agent and wait until it hovers."""
    arm_if_disarmed(http, [agent])
    assert http.post(f"/api/agents/{agent}/takeoff").status_code == 200
    wait_for(http, lambda s: s[agent]["state"] == "hovering", 20, "hovering")


def health(http) -> dict:
    return http.get("/api/health").json()["backends"]["mavlink"]


def test_physical_and_virtual_fly_arm_takeoff_goal_land(server, http) -> None:
    physical = physical_of(server)
    assert physical.rig is not None and physical.rig.pid is not None  # the emulator is a child process
    assert physical.started_in_s < 5.0
    state = agents(http)
    assert [state[i]["backend"] for i in PHYSICAL] == ["mavlink"] * 3 and state[3]["backend"] == "sim"
    assert all(state[i]["link_ok"] and not state[i]["status_reason"] for i in PHYSICAL), state
    assert http.post("/api/swarm/arm").json()["ok"]
    assert http.post("/api/swarm/takeoff").json()["ok"]
    state = wait_for(http, lambda s: all(a["state"] == "hovering" for a in s.values()), 30, "all hovering")
    for i in range(6):
        assert state[i]["position_m"][2] == pytest.approx(1.0, abs=0.2), (i, state[i])
    deadline = time.monotonic() + 6.0  # measured over a 2 s window; start-up load on 2 cores can lower the first
    while min(rates := health(http)["mocap_forward_hz"]) < 30.0 and time.monotonic() < deadline:
        time.sleep(0.5)
    assert min(rates) >= 30.0, rates
    print("mocap forward rate [Hz]:", rates)
    # Through the forest's first pillars: the planner flies physical agents around virtual obstacles.
    goal = [-4.0, 1.0, 1.2]
    response = http.post("/api/swarm/goal", json={"position_m": goal, "spacing_m": 1.0})
    assert response.status_code == 200, response.text
    assert response.json()["ok"], response.text

    state = wait_for(http, lambda s: all(a["state"] == "hovering" for a in s.values()), 60, "goals reached")
    for i in range(6):
        assert not state[i]["colliding"]
    errors = arrival_errors_m(state)
    print("arrival error when all report hovering [m]:", {i: round(e, 3) for i, e in errors.items()})
    assert sorted(errors) == list(range(6)), state
    assert all(errors[i] < VIRTUAL_ARRIVAL_TOLERANCE_M for i in VIRTUAL), errors
    assert all(errors[i] < PHYSICAL_ARRIVAL_TOLERANCE_M for i in PHYSICAL), errors
    time.sleep(2.0)  # and they stay there (no drift away from the slot once "reached")
    errors = arrival_errors_m(agents(http))
    print("arrival error 2 s later [m]:", {i: round(e, 3) for i, e in errors.items()})
    assert all(errors[i] < PHYSICAL_ARRIVAL_TOLERANCE_M for i in PHYSICAL), errors
    assert http.post("/api/swarm/land").json()["ok"]
    wait_for(http, lambda s: all(a["state"] == "landed" for a in s.values()), 30, "all landed")


def test_mocap_dropout_holds_with_the_reason_in_rest(server, http) -> None:
    physical = physical_of(server)
    agent = 2
    take_off_alone(http, agent)
    physical.rig.set_mocap_dropout("phys-2", True)
    started = time.monotonic()
    state = wait_for(http, lambda s: "mocap dropout" in (s[agent]["status_reason"] or ""), 3, "dropout reason")
    assert time.monotonic() - started < 1.5
    assert "holding" in state[agent]["status_reason"]
    assert health(http)["holding"][agent]
    ui = ui_of(server)  # the operator UI says why: in the agent's status row and as a notification
    deadline = time.monotonic() + 2.0
    while "mocap dropout" not in ui.panel.table.content and time.monotonic() < deadline:
        time.sleep(0.05)
    assert "mocap dropout" in ui.panel.table.content, ui.panel.table.content
    assert any(title == f"Agent {agent}" and "mocap dropout" in text for title, text in ui.notices), ui.notices
    time.sleep(1.0)
    held = agents(http)[agent]
    assert abs(held["position_m"][2] - 1.0) < 0.25 and held["speed_m_s"] < 0.3, held
    physical.rig.set_mocap_dropout("phys-2", False)
    wait_for(http, lambda s: not s[agent]["status_reason"], 3, "dropout cleared")
    assert not health(http)["holding"][agent]
    assert http.post(f"/api/agents/{agent}/land").status_code == 200
    wait_for(http, lambda s: s[agent]["state"] == "landed", 20, "landed")


def test_link_drop_is_link_lost_within_3_s_static_for_the_planner_and_recovers(server, http) -> None:
    physical = physical_of(server)
    station = server.ctx.station
    seen: list = []
    runner = station.planner
    submit = runner.submit
    runner.submit = lambda inputs: (seen.append(inputs), submit(inputs))[1]  # type: ignore[method-assign]
    try:
        physical.rig.set_link_down(1, True)
        started = time.monotonic()
        state = wait_for(http, lambda s: s[1]["state"] == "link_lost", LINK_LOST_LIMIT_S + 1, "link_lost")
        detected = time.monotonic() - started
        assert detected < LINK_LOST_LIMIT_S, detected
        assert not state[1]["link_ok"] and "link lost" in state[1]["status_reason"]
        print(f"link_lost detected after {detected:.2f} s")
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not (seen and seen[-1].static[1]):
            time.sleep(0.05)
        assert seen and seen[-1].static[1] and not seen[-1].static[0]
    finally:
        physical.rig.set_link_down(1, False)
        runner.submit = submit  # type: ignore[method-assign]
    wait_for(http, lambda s: s[1]["state"] != "link_lost" and s[1]["link_ok"], 5, "link restored")


def test_offboard_stream_stopping_engages_the_vehicle_failsafe_and_the_gcs_shows_it(server, http) -> None:
    physical = physical_of(server)
    agent = 0
    take_off_alone(http, agent)
    assert health(http)["modes"][agent] == "OFFBOARD"
    # A one-way radio fault: the vehicle's telemetry still comes down, our setpoints no longer reach it.
    physical.rig.set_uplink_down(agent, True)
    started = time.monotonic()
    try:
        state = wait_for(http, lambda s: "vehicle failsafe" in (s[agent]["status_reason"] or ""), 5, "failsafe")
        shown_after = time.monotonic() - started
        reason = state[agent]["status_reason"]
        print(f"failsafe shown after {shown_after:.2f} s: {reason!r}")
        assert shown_after < FAILSAFE_SHOWN_LIMIT_S
        assert "AUTO.LOITER" in reason or "AUTO.LAND" in reason, reason
        assert "offboard signal lost" in reason.lower(), reason
        assert state[agent]["link_ok"]  # not a link loss: the heartbeats still arrive
        assert health(http)["modes"][agent] in ("AUTO.LOITER", "AUTO.LAND")
        ui = ui_of(server)
        def notified() -> bool:
            return any(title == f"Agent {agent}" and "offboard signal lost" in text.lower()
                       for title, text in list(ui.notices))

        deadline = time.monotonic() + 2.0  # the table and the notification come from the UI loop's next ticks
        while not ("vehicle failsafe" in ui.panel.table.content and notified()) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "vehicle failsafe" in ui.panel.table.content, ui.panel.table.content
        assert notified(), list(ui.notices)
        # The GCS follows the vehicle instead of fighting it: hovering where it holds, no goal, no OFFBOARD request.
        state = wait_for(http, lambda s: s[agent]["state"] in ("hovering", "landing"), 1, "the GCS follows")
        assert state[agent]["goal_m"] is None, state[agent]
        # The emulator's failsafe goes on from hold to land (COM_OBL_HOLD_T = 2 s); the status and the state follow.
        state = wait_for(http, lambda s: "AUTO.LAND" in (s[agent]["status_reason"] or ""), 5, "failsafe landing")
        assert "landing" in state[agent]["status_reason"].lower()
        wait_for(http, lambda s: s[agent]["state"] == "landing", 2, "the GCS state follows the vehicle's landing")
    finally:
        physical.rig.set_uplink_down(agent, False)
    # The uplink is back, but the GCS does not take the vehicle back by itself: it lands and disarms on its own.
    wait_for(http, lambda s: s[agent]["state"] in ("landed", "disarmed"), 20, "landed")
    assert health(http)["modes"][agent] != "OFFBOARD", health(http)["modes"]
    wait_for(http, lambda s: s[agent]["state"] == "disarmed" and s[agent]["motors_off"], 5, "disarmed by the vehicle")
    # The operator takes control back: arm and take off request OFFBOARD again.
    take_off_alone(http, agent)
    assert health(http)["modes"][agent] == "OFFBOARD"
    assert not agents(http)[agent]["status_reason"]
    assert http.post(f"/api/agents/{agent}/land").status_code == 200
    wait_for(http, lambda s: s[agent]["state"] == "landed", 20, "landed")


@pytest.mark.slow
def test_garbage_to_the_gcs_port_for_10_s_is_counted_and_harmless(server, http) -> None:
    physical = physical_of(server)
    port = physical.link.connections[0].local_port
    before = health(http)["garbage"]
    rng = random.Random(5)
    codec = new_codec(1, 1)
    good = pack(codec, MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3))
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            if rng.random() < 0.5:
                data = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
            else:  # a MAVLink 2 frame with a broken checksum, or cut short
                frame = bytearray(good)
                frame[-1] ^= 0xFF
                data = bytes(frame[: rng.randint(3, len(frame))]) if rng.random() < 0.5 else bytes(frame)
            sock.sendto(data, ("127.0.0.1", port))
            sent += 1
            if sent % 200 == 0:
                time.sleep(0.01)
                assert all(agents(http)[i]["link_ok"] for i in PHYSICAL)
    after = health(http)["garbage"]
    bad = (after["bad_frames"] - before["bad_frames"]) + (after["bad_bytes"] - before["bad_bytes"])
    assert bad > 0 and after["messages"] > before["messages"], (before, after)
    assert all(a["link_ok"] for i, a in agents(http).items() if i in PHYSICAL)
    print(f"garbage: {sent} datagrams in 10 s; counted {after}")


def test_estop_force_disarm_acknowledged_by_every_vehicle_within_100_ms(server, http) -> None:
    physical = physical_of(server)
    arm_if_disarmed(http, PHYSICAL)
    assert http.post("/api/swarm/takeoff", json={"agents": list(PHYSICAL)}).status_code == 200
    wait_for(http, lambda s: any(s[i]["position_m"][2] > 0.4 for i in PHYSICAL), 20, "airborne")
    count = len(physical.backend.estop_results())
    response = http.post("/api/swarm/estop")
    assert response.status_code == 200
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and len(physical.backend.estop_results()) < count + 3:
        time.sleep(0.005)
    results = physical.backend.estop_results()[count:]
    assert sorted(r.system_id for r in results) == [1, 2, 3], results
    assert all(r.accepted and r.elapsed_s < ESTOP_ACK_LIMIT_S for r in results), results
    print("e-stop ack latency [ms]:", [round(1e3 * r.elapsed_s, 2) for r in results])
    wait_for(http, lambda s: all(s[i]["state"] == "estop" and s[i]["motors_off"] for i in PHYSICAL), 3, "estop")


def test_killing_the_emulator_makes_every_physical_agent_link_lost(server, http) -> None:
    physical = physical_of(server)
    physical.rig.kill()
    started = time.monotonic()
    state = wait_for(http, lambda s: all(not s[i]["link_ok"] for i in PHYSICAL), LINK_LOST_LIMIT_S + 1, "lost")
    assert time.monotonic() - started < LINK_LOST_LIMIT_S
    assert all("link lost" in state[i]["status_reason"] for i in PHYSICAL)
    assert all(state[i]["link_ok"] for i in VIRTUAL)
