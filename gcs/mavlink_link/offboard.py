"""`OffboardSequence`: one vehicle's way into OFFBOARD, stepped by the link's scheduler thread.

The sequence (see `MavlinkLink.start_offboard`): after the warm-up stream it requests OFFBOARD
until a request is accepted, the vehicle refuses it for good (UNSUPPORTED), `requests`
requests failed (each with the command retries) or the sequence is cancelled; `result`
resolves then, and an `offboard_retry` / `offboard_failed` / `offboard_accepted` event tells
each step. Only the scheduler thread calls `step`; `cancel` may come from any thread.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Future
from contextlib import AbstractContextManager
from typing import Any, Protocol

from gcs.mavlink_link.commands import RESULT_SUPERSEDED, CommandResult
from gcs.mavlink_link.events import LinkEvent, LinkEventKind
from gcs.mavlink_link.protocol import MAV


class OffboardWish(Protocol):
    """The link's record of a vehicle: whether we asked for OFFBOARD (its leaving it then is a failsafe)."""

    offboard_wanted: bool


class OffboardSequence:
    """One offboard sequence of vehicle `system_id` started at `now_s` [s] (see module doc).

    Args:
        system_id: the vehicle.
        now_s: the link's time at the start [s].
        warmup_s: setpoints streamed before the first request [s].
        requests: OFFBOARD requests at most.
        retry_interval_s: pause after a refused or unanswered request [s].
        lock: the link's lock, which guards `vehicle` and the cancellation.
        vehicle: its `offboard_wanted` is set with each request and cleared by a refusal.
        send_request: sends one OFFBOARD request (DO_SET_MODE with the command retries).
        publish: hands an event to the link's subscribers.
    """

    def __init__(
        self,
        system_id: int,
        now_s: float,
        *,
        warmup_s: float,
        requests: int,
        retry_interval_s: float,
        lock: AbstractContextManager[Any],
        vehicle: OffboardWish,
        send_request: Callable[[], Future[CommandResult]],
        publish: Callable[[LinkEvent], None],
    ) -> None:
        self.system_id = system_id
        self.result: Future[CommandResult] = Future()
        self._requests = requests
        self._retry_interval_s = retry_interval_s
        self._lock = lock
        self._vehicle = vehicle
        self._send_request = send_request
        self._publish = publish
        self._cancelled = False
        self._started_s = now_s
        self._next_request_s = now_s + warmup_s
        self._sent = 0
        """Requests sent so far."""
        self._pending: Future[CommandResult] | None = None

    @property
    def done(self) -> bool:
        return self.result.done()

    def cancel(self) -> None:
        """Stop after the pending request (call with the link's lock held); `result` then resolves SUPERSEDED
        or with that request's result."""
        self._cancelled = True

    def step(self, now_s: float) -> None:
        """Send the next request when it is due; handle the pending one's outcome once it arrived."""
        if self.done:
            return
        if self._pending is None:
            if now_s >= self._next_request_s:
                self._request(now_s)
        elif self._pending.done():
            outcome = self._pending.result()
            self._pending = None
            self._handle(outcome, now_s)

    def _request(self, now_s: float) -> None:
        with self._lock:
            cancelled = self._cancelled
            if not cancelled:
                self._vehicle.offboard_wanted = True
        if cancelled:
            elapsed_s = now_s - self._started_s
            command = MAV.MAV_CMD_DO_SET_MODE
            self.result.set_result(CommandResult(self.system_id, command, RESULT_SUPERSEDED, self._sent, elapsed_s))
            return
        self._sent += 1
        self._pending = self._send_request()

    def _handle(self, outcome: CommandResult, now_s: float) -> None:
        if outcome.accepted:
            self._emit(LinkEventKind.OFFBOARD_ACCEPTED, outcome, now_s)
            self.result.set_result(outcome)
            return
        with self._lock:
            current = not self._cancelled
            if current:
                self._vehicle.offboard_wanted = False
        if not current or outcome.result == RESULT_SUPERSEDED:
            self.result.set_result(outcome)
            return
        if self._sent >= self._requests or outcome.result == MAV.MAV_RESULT_UNSUPPORTED:
            self._emit(LinkEventKind.OFFBOARD_FAILED, outcome, now_s)
            self.result.set_result(outcome)
            return
        self._emit(LinkEventKind.OFFBOARD_RETRY, outcome, now_s, retry_in_s=self._retry_interval_s)
        self._next_request_s = now_s + self._retry_interval_s

    def _emit(self, kind: LinkEventKind, outcome: CommandResult, now_s: float, retry_in_s: float = math.nan) -> None:
        event = LinkEvent(
            kind, self.system_id, now_s, result=outcome, request=self._sent, requests=self._requests,
            retry_in_s=retry_in_s,
        )  # fmt: skip
        self._publish(event)
