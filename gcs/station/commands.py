"""The one command path: operator commands from REST and the UI, and their per-agent results.

Both adapters build an `OperatorCommand` and hand it to the `CommandDispatcher`, which
runs it on the server's asyncio loop (the only place agent state changes). The viser UI
calls from its own threads through `submit_threadsafe` (asyncio.run_coroutine_threadsafe).

The e-stop takes a fast lane inside this path: it runs at once in whichever thread sends
it (the REST fast-lane loop, a viser callback), never queued behind a busy tick of the
server loop; the station makes it safe from any thread (`Station.execute`). Its history
entry is kept at once, and the listeners (the recorder) are told on the server loop.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

from gcs.agents.state_machine import Command
from gcs.station.manoeuvres import ManoeuvreRequest

ErrorKind = Literal["unknown_agent", "invalid_goal", "illegal_transition", "bad_request"]
CommandSource = Literal["rest", "ui", "cli", "test", "benchmark"]


@dataclass(frozen=True, slots=True)
class OperatorCommand:
    """One operator command.

    Attributes:
        command: ARM, DISARM, TAKEOFF, LAND, GOAL, ESTOP or MANOEUVRE.
        agent_ids: the selection; None for every agent.
        goal_m: goal [m; ENU] for GOAL (the centre of the formation for several agents).
        spacing_m: formation spacing [m] for a GOAL to several agents (None: the station default).
        source: which interface sent it.
        received_at_s: monotonic time [s] the interface received it.
        manoeuvre: the identification manoeuvre of a MANOEUVRE command.
    """

    command: Command
    agent_ids: tuple[int, ...] | None = None
    goal_m: tuple[float, float, float] | None = None
    spacing_m: float | None = None
    source: CommandSource = "rest"
    received_at_s: float = 0.0
    manoeuvre: ManoeuvreRequest | None = None


@dataclass(frozen=True, slots=True)
class AgentOutcome:
    """What one agent did with a command: accepted (and its new state) or refused (and why)."""

    agent_id: int
    accepted: bool
    state: str
    reason: str | None = None
    goal_m: tuple[float, float, float] | None = None


@dataclass(frozen=True, slots=True)
class CommandResult:
    """Result of one command.

    Attributes:
        command: command name ("takeoff").
        outcomes: one per selected agent.
        error: set when no agent accepted (or the request itself was invalid).
        message: summary, or the reason of the error.
        received_at_s, executed_at_s: monotonic times [s].
    """

    command: str
    outcomes: tuple[AgentOutcome, ...]
    error: ErrorKind | None
    message: str
    received_at_s: float
    executed_at_s: float

    @property
    def accepted_ids(self) -> list[int]:
        return [o.agent_id for o in self.outcomes if o.accepted]

    @property
    def refused(self) -> list[AgentOutcome]:
        return [o for o in self.outcomes if not o.accepted]


class CommandExecutor(Protocol):
    def execute(self, command: OperatorCommand) -> CommandResult: ...

    def select_planner(self, name: str) -> str: ...

    def select_controller(self, name: str) -> str: ...


class CommandListener(Protocol):
    """Told of every command and selection after it ran (the session recorder)."""

    def command_done(self, command: OperatorCommand, result: CommandResult) -> None: ...

    def selection_done(self, kind: str, name: str, error: str | None) -> None: ...


class CommandDispatcher:
    """Runs commands on the server loop, in the order they arrive; an e-stop at once, from any thread.

    Args:
        executor: the station.
        clock: monotonic time source [s] for receive stamps.
    """

    def __init__(self, executor: CommandExecutor, clock: Callable[[], float] = time.monotonic) -> None:
        self.executor = executor
        self.clock = clock
        self.loop: asyncio.AbstractEventLoop | None = None
        self.history: list[CommandResult] = []
        self._history_limit = 200
        self.listeners: list[CommandListener] = []
        self._history_lock = threading.Lock()

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        """Remember the server loop (call from it at start-up)."""
        self.loop = loop

    async def submit(self, command: OperatorCommand) -> CommandResult:
        """Execute a command: an e-stop at once in this thread, anything else on the server loop."""
        if command.command == Command.ESTOP or self._on_server_loop():
            return self.run(command)
        assert self.loop is not None  # _on_server_loop is True while unbound
        return await asyncio.wrap_future(asyncio.run_coroutine_threadsafe(self.submit(command), self.loop))

    def run(self, command: OperatorCommand) -> CommandResult:
        """Execute now in the calling thread (the server loop; any thread for an e-stop)."""
        result = self.executor.execute(command)
        with self._history_lock:
            self.history.append(result)
            del self.history[: -self._history_limit]
        loop = self.loop
        if self._on_server_loop() or loop is None or loop.is_closed():
            self._tell(command, result)
        else:  # the fast lane: the bookkeeping catches up on the server loop
            try:
                loop.call_soon_threadsafe(self._tell, command, result)
            except RuntimeError:  # the loop closed meanwhile (shutdown)
                self._tell(command, result)
        return result

    def _tell(self, command: OperatorCommand, result: CommandResult) -> None:
        for listener in self.listeners:
            listener.command_done(command, result)

    def _on_server_loop(self) -> bool:
        if self.loop is None:
            return True
        try:
            return asyncio.get_running_loop() is self.loop
        except RuntimeError:  # a plain thread
            return False

    async def select_planner(self, name: str) -> str:
        """Swap the planner. Its new runner (a process start and its grids: a second or more) is
        built in a worker thread, so the server loop's physics, control and UI keep their rates;
        the station swaps it in under its lock."""
        return await self._select("planner", self.executor.select_planner, name, in_thread=True)

    async def select_controller(self, name: str) -> str:
        return await self._select("controller", self.executor.select_controller, name, in_thread=False)

    async def _select(self, kind: str, select: Callable[[str], str], name: str, *, in_thread: bool) -> str:
        try:
            chosen = await asyncio.to_thread(select, name) if in_thread else select(name)
        except ValueError as error:
            for listener in self.listeners:
                listener.selection_done(kind, name, str(error))
            raise
        for listener in self.listeners:
            listener.selection_done(kind, chosen, None)
        return chosen

    def submit_threadsafe(self, command: OperatorCommand) -> concurrent.futures.Future[CommandResult]:
        """From another thread (viser callbacks): schedule on the server loop, get a Future.

        An e-stop runs here and now, in the calling thread; its Future is already done.
        """
        if self.loop is None:
            raise RuntimeError("the dispatcher is not bound to the server loop yet")
        if command.command == Command.ESTOP:
            done: concurrent.futures.Future[CommandResult] = concurrent.futures.Future()
            try:
                done.set_result(self.run(command))
            except Exception as error:  # handed to the caller like a failure on the loop would be
                done.set_exception(error)
            return done
        return asyncio.run_coroutine_threadsafe(self.submit(command), self.loop)
