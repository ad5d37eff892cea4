"""Two event loops behind one HTTP port, so that an e-stop never waits for the busy server loop.

The server loop runs physics at 500 Hz, control, planning and the UI; a request queued behind
a catch-up batch or a planning tick waited tens of milliseconds before its handler started
(issue #4: e-stop p99 ~80 ms on a quiet machine, the handler itself 0.03 ms). `FastLaneApp`
wraps the ASGI app: uvicorn serves HTTP on its own loop, and

- the fast-lane routes (the e-stops) run right there: parsing, the token check and the
  handler (which goes through the one command path, `CommandDispatcher.submit`) never queue
  behind a tick;
- everything else — the lifespan, which owns the server loop's loops, and every other
  route — runs on the server loop, a thread of its own started with the lifespan, with
  the ASGI `receive` / `send` calls carried back to uvicorn's loop.

So agent state still changes on one loop only, except for the e-stop, which the station
makes safe from any thread (`gcs.station.station`).
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Awaitable, Callable
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

FastLaneTest = Callable[[Scope], bool]
"""True for the HTTP requests served on uvicorn's loop."""

_START_TIMEOUT_S = 10.0


class FastLaneApp:
    """ASGI app: `fast_lane` requests on the HTTP loop, the rest (and the lifespan) on the server loop.

    Args:
        app: the FastAPI app (its lifespan runs on the server loop).
        fast_lane: which HTTP requests to serve on uvicorn's loop.
        thread_name: name of the server loop's thread.
    Needs uvicorn's lifespan "on": the server loop starts with the lifespan and stops after it.
    """

    def __init__(self, app: ASGIApp, fast_lane: FastLaneTest, *, thread_name: str = "gcs-loop") -> None:
        self.app = app
        self.fast_lane = fast_lane
        self.thread_name = thread_name
        self.loop: asyncio.AbstractEventLoop | None = None
        """The server loop while it runs."""
        self._thread: threading.Thread | None = None
        self._stop: asyncio.Event | None = None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and self.fast_lane(scope):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "lifespan":
            await self._lifespan(scope, receive, send)
            return
        await self._on_server_loop(scope, receive, send)

    async def _lifespan(self, scope: Scope, receive: Receive, send: Send) -> None:
        """The app's lifespan on a server loop started for it; uvicorn hears "shut down" once that loop is gone."""
        done: list[Message] = []

        async def send_when_stopped(message: Message) -> None:
            if message["type"] in ("lifespan.shutdown.complete", "lifespan.shutdown.failed"):
                done.append(message)  # held: once told, uvicorn ends its loop and would cancel this call
            else:
                await send(message)

        self._start()
        try:
            await self._on_server_loop(scope, receive, send_when_stopped)
        finally:
            self._shut_down()
        for message in done:
            await send(message)

    async def _on_server_loop(self, scope: Scope, receive: Receive, send: Send) -> None:
        loop = self.loop
        if loop is None:
            raise RuntimeError("the server loop is not running (uvicorn must run the lifespan)")
        here = asyncio.get_running_loop()

        def back(call: Callable[..., Awaitable[Any]]) -> Callable[..., Awaitable[Any]]:
            async def on_http_loop(*args: Any) -> Any:  # receive() / send(message), from the server loop
                async def there() -> Any:
                    return await call(*args)

                return await asyncio.wrap_future(asyncio.run_coroutine_threadsafe(there(), here))

            return on_http_loop

        async def work() -> None:
            await self.app(scope, back(receive), back(send))

        await asyncio.wrap_future(asyncio.run_coroutine_threadsafe(work(), loop))

    def _start(self) -> None:
        if self._thread is not None:
            return
        ready = threading.Event()

        async def main() -> None:
            self._stop = asyncio.Event()
            self.loop = asyncio.get_running_loop()
            ready.set()
            await self._stop.wait()

        def run() -> None:
            try:
                asyncio.run(main())
            finally:
                self.loop = None
                ready.set()

        self._thread = threading.Thread(target=run, name=self.thread_name, daemon=True)
        self._thread.start()
        if not ready.wait(_START_TIMEOUT_S) or self.loop is None:
            raise RuntimeError("the server loop did not start")

    def _shut_down(self) -> None:
        loop, stop, thread = self.loop, self._stop, self._thread
        if loop is not None and stop is not None:
            loop.call_soon_threadsafe(stop.set)
        if thread is not None:
            thread.join(_START_TIMEOUT_S)
        self._thread = None
