"""COMMAND_LONG with COMMAND_ACK tracking, retries and timeouts (one tracker per link).

A command is sent at once from the caller's thread (the e-stop path must not wait for a
scheduler tick), then re-sent with `confirmation` incremented every `retry_interval_s`
until its ACK arrives or the retries run out. MAV_RESULT_IN_PROGRESS keeps it alive
without re-sending. Results are `concurrent.futures.Future`s, so thread code can block on
them and asyncio code can `await asyncio.wrap_future(...)`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass

from gcs.mavlink_link.protocol import AUTOPILOT_COMPONENT_ID, MAV

RESULT_TIMEOUT = -1
"""CommandResult.result when no ACK arrived in time."""
RESULT_SUPERSEDED = -2
"""CommandResult.result when the same command to the same vehicle was sent again before its ACK."""
DEFAULT_RETRY_INTERVAL_S = 0.25
DEFAULT_RETRIES = 3
IN_PROGRESS_TIMEOUT_S = 5.0
"""How long an IN_PROGRESS command may stay silent before it times out [s]."""


@dataclass(frozen=True, slots=True)
class CommandResult:
    """Outcome of one command.

    Attributes:
        system_id: target vehicle.
        command: MAV_CMD id.
        result: MAV_RESULT, or RESULT_TIMEOUT / RESULT_SUPERSEDED.
        attempts: frames sent.
        elapsed_s: from the first send to the ACK or the timeout [s].
    """

    system_id: int
    command: int
    result: int
    attempts: int
    elapsed_s: float

    @property
    def accepted(self) -> bool:
        return self.result == MAV.MAV_RESULT_ACCEPTED

    @property
    def result_name(self) -> str:
        if self.result == RESULT_TIMEOUT:
            return "TIMEOUT"
        if self.result == RESULT_SUPERSEDED:
            return "SUPERSEDED"
        entry = MAV.enums["MAV_RESULT"].get(self.result)
        return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(self.result)


@dataclass(slots=True)
class _Pending:
    system_id: int
    command: int
    params: tuple[float, ...]
    future: Future[CommandResult]
    started_s: float
    next_send_s: float
    attempts: int
    retries_left: int
    retry_interval_s: float
    in_progress: bool = False


Sender = Callable[[int, MAV.MAVLink_message], bool]


class CommandTracker:
    """Pending commands keyed by (system id, command id).

    Args:
        send: sends a message to one vehicle; returns False if it could not.
        clock: monotonic time [s].
    """

    def __init__(self, send: Sender, clock: Callable[[], float]) -> None:
        self._send = send
        self._clock = clock
        self._lock = threading.Lock()
        self._pending: dict[tuple[int, int], _Pending] = {}

    def submit(
        self,
        system_id: int,
        command: int,
        params: Sequence[float] = (),
        *,
        retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
        retries: int = DEFAULT_RETRIES,
    ) -> Future[CommandResult]:
        """Send MAV_CMD `command` with up to seven params to `system_id`; the future resolves on ACK or timeout."""
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        padded = (*(float(p) for p in params), *([0.0] * (7 - len(params))))
        now = self._clock()
        future: Future[CommandResult] = Future()
        pending = _Pending(
            system_id, command, padded, future, now, now + retry_interval_s, 1, retries, retry_interval_s
        )
        with self._lock:
            previous = self._pending.pop((system_id, command), None)
            self._pending[(system_id, command)] = pending
        if previous is not None:
            self._finish(previous, RESULT_SUPERSEDED, now)
        self._send(system_id, self._message(pending, confirmation=0))
        return future

    def on_ack(self, system_id: int, ack: MAV.MAVLink_command_ack_message) -> None:
        """Handle a COMMAND_ACK from `system_id`."""
        now = self._clock()
        with self._lock:
            pending = self._pending.get((system_id, int(ack.command)))
            if pending is None:
                return
            if ack.result == MAV.MAV_RESULT_IN_PROGRESS:
                pending.in_progress = True
                pending.next_send_s = now + IN_PROGRESS_TIMEOUT_S
                return
            del self._pending[(system_id, int(ack.command))]
        self._finish(pending, int(ack.result), now)

    def poll(self) -> None:
        """Re-send what is due and time out what has no retries left (call a few times per retry interval)."""
        now = self._clock()
        resend: list[_Pending] = []
        expired: list[_Pending] = []
        with self._lock:
            for key, pending in list(self._pending.items()):
                if now < pending.next_send_s:
                    continue
                if pending.retries_left <= 0 or pending.in_progress:
                    expired.append(self._pending.pop(key))
                    continue
                pending.retries_left -= 1
                pending.attempts += 1
                pending.next_send_s = now + pending.retry_interval_s
                resend.append(pending)
        for pending in resend:
            self._send(pending.system_id, self._message(pending, confirmation=pending.attempts - 1))
        for pending in expired:
            self._finish(pending, RESULT_TIMEOUT, now)

    def pending_count(self) -> int:
        with self._lock:
            return len(self._pending)

    @staticmethod
    def _message(pending: _Pending, confirmation: int) -> MAV.MAVLink_command_long_message:
        return MAV.MAVLink_command_long_message(
            pending.system_id, AUTOPILOT_COMPONENT_ID, pending.command, min(confirmation, 255), *pending.params
        )

    @staticmethod
    def _finish(pending: _Pending, result: int, now: float) -> None:
        if not pending.future.done():
            pending.future.set_result(
                CommandResult(pending.system_id, pending.command, result, pending.attempts, now - pending.started_s)
            )
