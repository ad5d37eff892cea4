"""The MAVLink agent backend flies emulated PX4 vehicles through the agent-backend interface."""

from __future__ import annotations

import time

import numpy as np
import pytest

from gcs.agents.backend import MotorMode
from gcs.mavlink_link.backend import MavlinkBackend
from gcs.mavlink_link.link import LinkConfig, MavlinkLink
from gcs.px4_emulator.emulator import EmulatorConfig, VehicleEmulator
from gcs.types import AttitudeTarget, TrajectorySample

pytestmark = pytest.mark.integration


def test_backend_arms_flies_and_stops_motors():
    link = MavlinkLink(LinkConfig(connections=["udpin:127.0.0.1:0"]))
    link.start()
    port = link.connections[0].local_port
    emulator = VehicleEmulator(EmulatorConfig(count=2, base_port=port, shared_port=True)).start()
    backend = MavlinkBackend(link, [1, 2], own_link=True)
    try:
        assert link.wait_for_vehicles([1, 2], 5.0)
        telemetry = backend.telemetry()
        assert telemetry.link_ok.all() and telemetry.on_ground.all() and telemetry.motors_off.all()
        backend.arm(np.ones(2, dtype=bool))
        goal = telemetry.state.position + np.array([0.0, 0.0, 1.0])
        reference = TrajectorySample.hold(goal, 0.0)
        idle = AttitudeTarget(np.zeros(2), np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 3)), np.zeros((2, 3)))
        fly = np.full(2, MotorMode.FLY, dtype=np.int8)
        deadline = time.monotonic() + 8.0
        while time.monotonic() < deadline:
            backend.send_setpoints(idle, reference, fly)
            if np.all(np.abs(backend.telemetry().state.position[:, 2] - 1.0) < 0.15):
                break
            time.sleep(0.02)
        telemetry = backend.telemetry()
        assert np.all(np.abs(telemetry.state.position[:, 2] - 1.0) < 0.15), telemetry.state.position
        assert not telemetry.on_ground.any()
        backend.motors_off(np.array([True, False]), at_s=time.monotonic())
        # The armed flag arrives with the next HEARTBEAT (1 Hz, as PX4 sends it): wait up to two periods.
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not backend.telemetry().motors_off[0]:
            time.sleep(0.02)
        telemetry = backend.telemetry()
        assert telemetry.motors_off[0] and not telemetry.motors_off[1]
        assert any(r.accepted and r.command == 400 for r in backend.command_results)
    finally:
        backend.close()
        emulator.close()
