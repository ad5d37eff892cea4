"""The offboard sequence on a hand-driven clock: warm-up, bounded retries, cancellation (no sockets)."""

from __future__ import annotations

import threading
from concurrent.futures import Future
from dataclasses import dataclass

import pytest

from gcs.mavlink_link.commands import RESULT_SUPERSEDED, RESULT_TIMEOUT, CommandResult
from gcs.mavlink_link.events import LinkEvent, LinkEventKind
from gcs.mavlink_link.offboard import OffboardSequence
from gcs.mavlink_link.protocol import MAV

pytestmark = pytest.mark.unit


@dataclass
class _Vehicle:
    offboard_wanted: bool = False


class _Rig:
    def __init__(self, requests: int = 3) -> None:
        self.vehicle = _Vehicle()
        self.sent: list[Future[CommandResult]] = []
        self.events: list[LinkEvent] = []
        self.sequence = OffboardSequence(
            7, 10.0, warmup_s=0.5, requests=requests, retry_interval_s=1.0, lock=threading.RLock(),
            vehicle=self.vehicle, send_request=self._send, publish=self.events.append,
        )  # fmt: skip

    def _send(self) -> Future[CommandResult]:
        self.sent.append(Future())
        return self.sent[-1]

    def answer(self, result: int) -> None:
        self.sent[-1].set_result(CommandResult(7, MAV.MAV_CMD_DO_SET_MODE, result, 1, 0.01))


def test_the_first_request_waits_for_the_warm_up_and_an_acceptance_ends_the_sequence():
    rig = _Rig()
    rig.sequence.step(10.4)
    assert rig.sent == [] and not rig.vehicle.offboard_wanted
    rig.sequence.step(10.5)
    assert len(rig.sent) == 1 and rig.vehicle.offboard_wanted
    rig.answer(MAV.MAV_RESULT_ACCEPTED)
    rig.sequence.step(10.52)
    assert rig.sequence.done and rig.sequence.result.result().accepted
    assert [(e.kind, e.detail, e.time_s) for e in rig.events] == [
        (LinkEventKind.OFFBOARD_ACCEPTED, "request 1/3", 10.52)
    ]


def test_failed_requests_are_retried_after_the_interval_up_to_the_bound():
    rig = _Rig(requests=2)
    rig.sequence.step(10.5)
    rig.answer(RESULT_TIMEOUT)
    rig.sequence.step(11.0)
    assert not rig.vehicle.offboard_wanted
    rig.sequence.step(11.9)
    assert len(rig.sent) == 1
    rig.sequence.step(12.0)
    assert len(rig.sent) == 2 and rig.vehicle.offboard_wanted
    rig.answer(MAV.MAV_RESULT_TEMPORARILY_REJECTED)
    rig.sequence.step(12.1)
    assert rig.sequence.result.result().result == MAV.MAV_RESULT_TEMPORARILY_REJECTED
    assert [e.detail for e in rig.events] == [
        "OFFBOARD TIMEOUT (request 1/2); again in 1.0 s",
        "OFFBOARD TEMPORARILY_REJECTED (request 2/2)",
    ]
    assert [e.kind for e in rig.events] == [LinkEventKind.OFFBOARD_RETRY, LinkEventKind.OFFBOARD_FAILED]


def test_unsupported_ends_at_once():
    rig = _Rig()
    rig.sequence.step(10.5)
    rig.answer(MAV.MAV_RESULT_UNSUPPORTED)
    rig.sequence.step(10.6)
    assert rig.sequence.done and [e.kind for e in rig.events] == [LinkEventKind.OFFBOARD_FAILED]


def test_a_cancelled_sequence_resolves_superseded_when_its_next_request_is_due():
    rig = _Rig()
    rig.sequence.step(10.5)
    rig.answer(RESULT_TIMEOUT)
    rig.sequence.step(10.6)
    rig.sequence.cancel()
    rig.sequence.step(11.6)
    result = rig.sequence.result.result()
    assert result.result == RESULT_SUPERSEDED and result.attempts == 1
    assert len(rig.sent) == 1 and not rig.vehicle.offboard_wanted


def test_a_refusal_after_cancellation_leaves_the_wish_to_whoever_cancelled():
    rig = _Rig()
    rig.sequence.step(10.5)
    rig.sequence.cancel()
    rig.answer(RESULT_TIMEOUT)
    rig.sequence.step(10.6)
    assert rig.sequence.result.result().result == RESULT_TIMEOUT
    assert rig.vehicle.offboard_wanted and rig.events == []
