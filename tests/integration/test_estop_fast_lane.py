"""E-stop while the server loop is stalled: a real uvicorn server, the loop held busy on purpose.

The e-stop routes are served on uvicorn's own loop and the station turns the motors off from
any thread, so an e-stop (REST swarm and per-agent, and the UI's path through
`submit_threadsafe`) lands while the server loop cannot run at all; every other request waits
for the loop. No timing thresholds: the stall lasts until the test ends it, so "answered
during the stall" is a matter of order, not of speed (the speed is benchmarks/server.py's job).
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from gcs.agents.state_machine import Command
from gcs.app.server import BackgroundServer
from gcs.app.settings import RecordingConfig, ServerSettings, SwarmGroupConfig
from gcs.recording import schemas
from gcs.recording.reader import read_session
from gcs.station.commands import OperatorCommand
from tests.integration.server_helpers import TOKEN, agents, client, free_port, wait_for

pytestmark = pytest.mark.integration

SAFETY_RELEASE_S = 60.0
"""A stall ends on its own after this long [s], so a broken fast lane fails the test instead of hanging it."""


class LoopStall:
    """Holds an asyncio loop inside one callback until released: busy in Python bytecode, or asleep."""

    def __init__(self, loop: asyncio.AbstractEventLoop, *, busy: bool) -> None:
        self.loop, self.busy = loop, busy
        self.started, self.release, self.finished = threading.Event(), threading.Event(), threading.Event()
        self.released_at_s: float | None = None

    def _hold(self) -> None:
        self.started.set()
        deadline = time.monotonic() + SAFETY_RELEASE_S
        while not self.release.is_set() and time.monotonic() < deadline:
            if self.busy:
                sum(range(2_000))  # keeps the GIL but for the interpreter's forced switches
            else:
                self.release.wait(0.01)
        self.finished.set()

    def __enter__(self) -> LoopStall:
        self.loop.call_soon_threadsafe(self._hold)
        assert self.started.wait(30.0), "the server loop never ran the stall"
        return self

    def end(self) -> None:
        self.released_at_s = time.monotonic()
        self.release.set()
        assert self.finished.wait(30.0)

    def __exit__(self, *exc: object) -> None:
        if not self.release.is_set():
            self.end()


@pytest.fixture(scope="module")
def session_path(tmp_path_factory):
    return tmp_path_factory.mktemp("estop") / "session.mcap"


@pytest.fixture(scope="module")
def server(session_path):
    settings = ServerSettings(
        rest_port=0,
        viser_port=free_port(),
        token=TOKEN,
        world="forest",
        ui=False,
        recording=RecordingConfig(path=str(session_path)),
        swarm=[SwarmGroupConfig(count=3, kind="physical"), SwarmGroupConfig(count=3, kind="virtual")],
    )
    with BackgroundServer(settings, timeout_s=90.0) as running:
        yield running


def _take_off(http: httpx.Client) -> None:
    wait_for(http, lambda s: all(a["on_ground"] for a in s.values()), 20, "every agent on the ground")
    http.post("/api/swarm/disarm")  # from estop (after a previous test) or armed; refusals do not matter
    assert http.post("/api/swarm/arm").status_code == 200
    assert http.post("/api/swarm/takeoff").status_code == 200
    wait_for(http, lambda s: all(a["position_m"][2] > 0.2 for a in s.values()), 20, "every agent climbing")


@pytest.mark.parametrize("busy", [True, False], ids=["busy-loop", "blocked-loop"])
def test_rest_estop_lands_while_the_server_loop_is_stalled(server, busy: bool) -> None:
    ctx = server.ctx
    assert ctx is not None and ctx.dispatcher.loop is not None
    with client(server.rest_url) as http, client(server.rest_url, token=None) as anonymous:
        _take_off(http)
        ids = sorted(agents(http))
        with LoopStall(ctx.dispatcher.loop, busy=busy) as stall, ThreadPoolExecutor(1) as pool:
            waiting_read = pool.submit(lambda: (http.get("/api/agents"), time.monotonic()))
            sent = time.monotonic()
            one = http.post(f"/api/agents/{ids[0]}/estop")
            selection = http.post("/api/swarm/estop", json={"agents": ids[1:3]})
            swarm = http.post("/api/swarm/estop")
            refused = anonymous.post("/api/swarm/estop")
            telemetry = ctx.station.fleet.telemetry()
            assert not stall.finished.is_set(), "answered while the loop was stalled"
            stall.end()
            read, read_at = waiting_read.result(timeout=30.0)
        assert one.status_code == 200 and one.json()["accepted"] == [ids[0]], one.text
        assert selection.status_code == 200 and selection.json()["accepted"] == ids[1:3], selection.text
        assert swarm.status_code == 200 and swarm.json()["accepted"] == ids, swarm.text
        assert refused.status_code == 401 and "Bearer" in refused.json()["reason"]  # the token guards the fast lane
        assert telemetry.motors_off.all(), "motors off before the loop ran again"
        assert stall.released_at_s is not None
        assert sent <= telemetry.motors_off_at_s.min() and telemetry.motors_off_at_s.max() < stall.released_at_s
        # Everything else still runs on the server loop: the read sent first was answered after the stall.
        assert read.status_code == 200 and read_at > stall.released_at_s
        state = wait_for(http, lambda s: all(a["state"] == "estop" for a in s.values()), 10, "every agent in estop")
        assert all(a["motors_off"] for a in state.values())


def test_ui_estop_path_does_not_wait_for_the_server_loop(server) -> None:
    """The viser panel hands commands to `submit_threadsafe` from its threads; an e-stop is done on return."""
    ctx = server.ctx
    assert ctx is not None and ctx.dispatcher.loop is not None
    with client(server.rest_url) as http:
        _take_off(http)
        ids = sorted(agents(http))
        with LoopStall(ctx.dispatcher.loop, busy=True) as stall:
            land = ctx.dispatcher.submit_threadsafe(OperatorCommand(Command.LAND, source="ui"))
            estop = ctx.dispatcher.submit_threadsafe(
                OperatorCommand(Command.ESTOP, source="ui", received_at_s=time.monotonic())
            )
            assert estop.done(), "the e-stop future is complete when submit_threadsafe returns"
            assert not land.done(), "other commands wait for the server loop"
            assert ctx.station.fleet.telemetry().motors_off.all()
            assert not stall.finished.is_set()
            stall.end()
        assert estop.result().accepted_ids == ids
        assert land.result(timeout=30.0).command == "land"  # ran after the stall; refused by agents in estop
        wait_for(http, lambda s: all(a["state"] == "estop" for a in s.values()), 10, "every agent in estop")


def test_fast_lane_commands_are_recorded_in_order(server, session_path) -> None:
    """The e-stop's bookkeeping (history, recording) catches up on the server loop."""
    ctx = server.ctx
    assert ctx is not None
    with client(server.rest_url) as http:
        _take_off(http)
        assert http.post("/api/swarm/estop").status_code == 200
        assert ctx.dispatcher.history[-1].command == "estop"
    errors: list[logging.LogRecord] = []
    handler = logging.Handler(logging.ERROR)
    handler.emit = errors.append  # type: ignore[method-assign]
    uvicorn_log = logging.getLogger("uvicorn.error")
    uvicorn_log.addHandler(handler)
    try:
        server.__exit__(None, None, None)  # closes the recording (the module's last test)
    finally:
        uvicorn_log.removeHandler(handler)
    assert not errors, [r.getMessage() for r in errors]  # the two loops shut down cleanly (no lifespan error)
    commands = [(c["source"], c["command"]["command"]) for c in read_session(session_path).payloads(schemas.COMMANDS)]
    estops = [source for source, name in commands if name == "estop"]
    # Per parametrized run: one agent, a selection and the swarm from REST; one from the UI path; the last one.
    assert estops == ["rest"] * 6 + ["ui", "rest"], commands
    assert commands[-1] == ("rest", "estop")
