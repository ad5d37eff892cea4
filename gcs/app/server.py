"""The operator server: config -> world, agents, planner, controller, REST API and viser UI, on one clock.

`create_app(settings)` returns a FastAPI app whose lifespan builds everything (nothing is
built at import time) and runs the loops on the app's asyncio loop in a TaskGroup: the
fixed-rate scheduler (physics 500 Hz, control 50 Hz, planning 10 Hz) and the UI loop
(>= 20 Hz). viser runs its own loop in its own thread (it cannot be mounted inside FastAPI)
and hands operator actions to this loop through the command dispatcher.

`serve` runs uvicorn on its own loop and the app (lifespan, loops and every route but the
e-stops) on this server loop in a thread of its own (`gcs.api.fast_lane`): an e-stop request
is parsed, checked and executed without waiting for a physics batch or a planning tick.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import secrets
import socket
import sys
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Coroutine
from dataclasses import dataclass, field
from typing import Any

import uvicorn
from fastapi import FastAPI

from gcs.api import rest
from gcs.api.fast_lane import FastLaneApp
from gcs.app.assembly import Assembly, build
from gcs.app.context import ServerContext
from gcs.app.settings import ServerSettings
from gcs.observers.recording_tap import start_recording
from gcs.station.commands import CommandDispatcher
from gcs.station.gil import GilHandOver
from gcs.station.scheduler import PeriodicLoop

logger = logging.getLogger(__name__)

ReadyCallback = Callable[[ServerContext], None]
GIL_SWITCH_INTERVAL_S = 0.001


def create_app(
    settings: ServerSettings,
    *,
    clock: Callable[[], float] = time.monotonic,
    rest_url: str | None = None,
    on_ready: ReadyCallback | None = None,
) -> FastAPI:
    """The FastAPI app of the operator server.

    Args:
        settings: validated server settings.
        clock: monotonic time source [s] shared by the scheduler, command stamps and health.
        rest_url: the REST API's address, for the printed URLs.
        on_ready: called once the loops and the UI run (prints the URLs in `gcs up`).
    """

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # Hand-over points in the loop: a thread waiting for the GIL (the e-stop lane) gets it (gcs.station.gil).
        # The assembly releases in reverse order: the e-stop first, then the UI, the recording, the
        # planner process and the backends' links (also when start-up fails half way).
        with build(settings, clock, planner_process=True, hand_over=GilHandOver()) as assembly:
            await assembly.start()  # MAVLink link, mocap and the emulated rig; waits for every vehicle
            assembly.station.control(0.0)  # warm up the first (allocating) calls before the clock starts
            # Move everything built so far out of the collector's reach: a full collection of the start-up heap
            # (numba, scipy, the world) paused the loop for ~40 ms, twice the e-stop budget.
            gc.collect()
            gc.freeze()
            ctx = open_context(assembly, clock, rest_url)
            app.state.context = ctx
            assembly.on_close(lambda: setattr(app.state, "context", None))
            open_recording(ctx)
            open_ui(ctx, clock)
            assembly.on_close(assembly.station.estop_all)  # leave nothing spinning
            async with run_loops(ctx) as tasks:
                app.state.tasks = tasks  # keep references (STYLE 10)
                if on_ready is not None:
                    on_ready(ctx)
                yield

    app = FastAPI(
        title="gcs operator API",
        version="0.1.0",
        description=(
            "Agents, world, flight commands and health of the mixed-reality swarm ground control station. "
            "Control actions (POST, PUT) need `Authorization: Bearer <token>`; the token is printed by `gcs up`."
        ),
        lifespan=lifespan,
    )
    app.state.context = None
    rest.install(app)
    return app


def open_context(assembly: Assembly, clock: Callable[[], float], rest_url: str | None) -> ServerContext:
    """The running server's context: the command path bound to this loop, the token and the URLs."""
    dispatcher = CommandDispatcher(assembly.station, clock)
    dispatcher.bind(asyncio.get_running_loop())
    ctx = ServerContext(assembly, dispatcher, assembly.settings.token or secrets.token_hex(16), clock)
    if rest_url is not None:
        ctx.urls.update(rest=f"{rest_url}/api", docs=f"{rest_url}/docs")
    return ctx


def open_recording(ctx: ServerContext) -> None:
    """Record the session (when enabled); the assembly closes the file."""
    settings = ctx.assembly.settings
    if not settings.recording.enabled:
        return
    tap = start_recording(settings.recording, settings.model_dump(mode="json"), ctx.station, ctx.dispatcher)
    ctx.assembly.on_close(tap.close)
    ctx.recording_health = tap.health
    ctx.urls["recording"] = str(tap.path)


def open_ui(ctx: ServerContext, clock: Callable[[], float]) -> None:
    """Serve the viser UI and make its render loop (when enabled); the assembly stops it."""
    settings = ctx.assembly.settings
    if not settings.ui:
        return
    from gcs.ui.app import OperatorUi  # viser only when the UI is wanted

    ui = OperatorUi(ctx, host=settings.host, port=settings.viser_port)
    ctx.assembly.on_close(ui.stop)
    ctx.ui_loop = PeriodicLoop("ui", settings.rates.ui_hz, ui.render, clock)
    ctx.urls["ui"] = ui.url


@contextlib.asynccontextmanager
async def run_loops(ctx: ServerContext) -> AsyncIterator[list[asyncio.Task[None]]]:
    """Run the scheduler's loops (and the UI loop) in a TaskGroup until the body returns."""
    stop = asyncio.Event()
    async with asyncio.TaskGroup() as group:
        tasks = [group.create_task(_guarded(ctx, "loops", ctx.assembly.scheduler.run(stop)), name="loops")]
        if ctx.ui_loop is not None:
            tasks.append(group.create_task(_guarded(ctx, "ui", ctx.ui_loop.run(stop)), name="ui"))
        try:
            yield tasks
        finally:
            stop.set()


async def _guarded(ctx: ServerContext, name: str, work: Coroutine[Any, Any, None]) -> None:
    """Run a loop; if it fails, stop every agent's motors and keep serving (health shows the fault)."""
    try:
        await work
    except Exception:
        logger.exception("the %s loop failed; emergency stop for every agent", name)
        ctx.station.estop_all()
        ctx.faults.append(f"{name} loop failed")


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket on host:port (port 0: an ephemeral one)."""
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


async def serve(
    settings: ServerSettings,
    *,
    on_ready: ReadyCallback | None = None,
    clock: Callable[[], float] = time.monotonic,
    started: Callable[[uvicorn.Server], Awaitable[None] | None] | None = None,
) -> None:
    """Run the server until it is told to exit (Ctrl-C, or `uvicorn.Server.should_exit`)."""
    # The planner thread holds the GIL for at most this long before the loop thread gets it back [s].
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    sock = bind_socket(settings.host, settings.rest_port)
    host, port = sock.getsockname()[:2]
    app = create_app(settings, clock=clock, rest_url=f"http://{host}:{port}", on_ready=on_ready)
    # E-stops on uvicorn's loop, the rest of the app on the server loop (its own thread).
    config = uvicorn.Config(FastLaneApp(app, rest.fast_lane(app)), log_level="warning", lifespan="on", access_log=False)
    server = uvicorn.Server(config)
    if started is not None:
        maybe = started(server)
        if maybe is not None:
            await maybe
    try:
        await server.serve(sockets=[sock])
    finally:
        sock.close()


@dataclass
class BackgroundServer:
    """The server in a thread with its own asyncio loop (tests, benchmarks, screenshots).

    Use as a context manager; `ctx` is the running server's context (read-only from
    outside its loop), `rest_url`, `ui_url` and `token` its addresses and token.
    """

    settings: ServerSettings
    timeout_s: float = 30.0
    ctx: ServerContext | None = None
    _thread: threading.Thread | None = None
    _server: uvicorn.Server | None = None
    _ready: threading.Event = field(default_factory=threading.Event)
    _error: BaseException | None = None

    def __enter__(self) -> BackgroundServer:
        def ready(ctx: ServerContext) -> None:
            self.ctx = ctx
            self._ready.set()

        def keep(server: uvicorn.Server) -> None:
            self._server = server

        def run() -> None:
            try:
                asyncio.run(serve(self.settings, on_ready=ready, started=keep))
            except BaseException as error:  # surfaced in __enter__
                self._error = error
                self._ready.set()

        self._thread = threading.Thread(target=run, name="gcs-server", daemon=True)
        self._thread.start()
        if not self._ready.wait(self.timeout_s) or self.ctx is None:
            raise RuntimeError(f"the server did not start: {self._error!r}")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(self.timeout_s)

    @property
    def rest_url(self) -> str:
        assert self.ctx is not None
        return self.ctx.urls["rest"].removesuffix("/api")

    @property
    def ui_url(self) -> str:
        assert self.ctx is not None
        return self.ctx.urls["ui"]

    @property
    def token(self) -> str:
        assert self.ctx is not None
        return self.ctx.token
