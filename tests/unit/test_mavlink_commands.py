"""Command tracking (retries, timeouts, IN_PROGRESS) and PX4 emulator command results, on a fake clock."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.mavlink_link.commands import RESULT_TIMEOUT, CommandTracker
from gcs.mavlink_link.protocol import MAV, OFFBOARD
from gcs.px4_emulator.vehicle import PhysicsView, Px4Behaviour

pytestmark = pytest.mark.unit


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_retries_then_times_out_and_ack_resolves():
    clock, sent = Clock(), []
    tracker = CommandTracker(lambda sid, m: sent.append(m) or True, clock)
    future = tracker.submit(1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), retry_interval_s=0.1, retries=2)
    for _ in range(4):
        clock.t += 0.11
        tracker.poll()
    assert [m.confirmation for m in sent] == [0, 1, 2]
    assert future.result(0).result == RESULT_TIMEOUT and future.result(0).attempts == 3
    second = tracker.submit(1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
    tracker.on_ack(1, MAV.MAVLink_command_ack_message(MAV.MAV_CMD_COMPONENT_ARM_DISARM, MAV.MAV_RESULT_ACCEPTED))
    assert second.result(0).accepted
    assert tracker.pending_count() == 0


def command(cmd: int, *params: float) -> MAV.MAVLink_command_long_message:
    p = [*params, *([float("nan")] * (7 - len(params)))]
    return MAV.MAVLink_command_long_message(1, 1, cmd, 0, *p)


def results(behaviour: Px4Behaviour, message, now: float) -> int:
    (ack,) = behaviour.handle(message, now)
    return int(ack.result)


def test_px4_command_results():
    b = Px4Behaviour(1, np.zeros(3))
    ground = PhysicsView(np.zeros(3), np.zeros(3), 0.0, True, 1.0)
    air = PhysicsView(np.array([0, 0, 2.0]), np.zeros(3), 0.0, False, 1.0)
    b.update(0.0, ground)
    offboard = command(MAV.MAV_CMD_DO_SET_MODE, 1.0, 6.0, 0.0)
    assert results(b, offboard, 0.0) == MAV.MAV_RESULT_TEMPORARILY_REJECTED  # no setpoint stream yet
    assert results(b, command(12345), 0.0) == MAV.MAV_RESULT_UNSUPPORTED
    assert results(b, command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), 0.0) == MAV.MAV_RESULT_ACCEPTED
    b.update(0.1, air)
    assert results(b, command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0.0), 0.1) == MAV.MAV_RESULT_DENIED  # in the air
    setpoint = MAV.MAVLink_set_position_target_local_ned_message(0, 1, 1, MAV.MAV_FRAME_LOCAL_NED, 2048, *[0.0] * 11)
    b.handle(setpoint, 0.2)
    assert results(b, offboard, 0.25) == MAV.MAV_RESULT_ACCEPTED and b.mode == OFFBOARD
    assert b.update(0.3, air).kind == "position"
    b.update(1.5, air)  # COM_OF_LOSS_T = 1 s without setpoints -> hold
    assert b.mode.name == "AUTO.LOITER"
    kill = command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0)
    assert results(b, kill, 1.6) == MAV.MAV_RESULT_ACCEPTED and not b.armed
    assert b.update(1.7, air).kind == "off"
