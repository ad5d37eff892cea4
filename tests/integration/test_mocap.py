"""Mocap: UDP pose stream from the mocap emulator (noise, dropout -> hold event), motioncapture mock."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from gcs.mocap.base import DropoutMonitor, MocapPose
from gcs.mocap.emulator import MocapEmulator, MocapEmulatorConfig
from gcs.mocap.motioncapture_backend import MotionCaptureSource
from gcs.mocap.udp_stream import UdpPoseSource, decode_poses, encode_poses

pytestmark = pytest.mark.integration


def wait(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return False


def test_wire_format_round_trip_and_rejects_garbage():
    data = encode_poses(1.5, [("cf1", np.array([1.0, 2.0, 3.0]), np.array([1.0, 0, 0, 0]))])
    (pose,) = decode_poses(data, 7.0)
    assert pose.name == "cf1" and pose.time_s == 7.0
    np.testing.assert_allclose(pose.position_m, [1, 2, 3])
    with pytest.raises(ValueError):
        decode_poses(b"\x00garbage", 0.0)


def test_emulated_mocap_streams_noisy_poses_and_dropout_makes_an_event():
    source = UdpPoseSource()
    monitor = DropoutMonitor({"phys-0": 0, "phys-1": 1}, dropout_timeout_s=0.2, clock=time.monotonic)
    received: list[MocapPose] = []
    source.on_pose(monitor.update)
    source.on_pose(received.append)
    source.start()
    truth = {"phys-0": np.array([0.0, 0.0, 1.0]), "phys-1": np.array([1.0, 0.0, 1.0])}
    config = MocapEmulatorConfig(rate_hz=100.0, noise_std_m=0.001, latency_s=0.01)
    emulator = MocapEmulator(
        lambda: [(n, p, np.array([1.0, 0, 0, 0])) for n, p in truth.items()], "127.0.0.1", source.port, config
    ).start()
    try:
        assert wait(lambda: len(monitor.latest) == 2, 2.0)
        time.sleep(0.5)
        errors = [np.linalg.norm(p.position_m - truth[p.name]) for p in received]
        assert 0.0 < np.mean(errors) < 0.005
        assert len(received) > 2 * 30  # >= 30 Hz per body
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.sendto(b"not json", ("127.0.0.1", source.port))
        emulator.forced_dropouts.add("phys-1")
        events = []
        assert wait(lambda: bool(events.extend(monitor.check()) or any(e.kind == "dropout" for e in events)), 2.0)
        assert [e.agent_id for e in events if e.kind == "dropout"] == [1]
        emulator.forced_dropouts.clear()
        assert wait(lambda: bool(events.extend(monitor.check()) or any(e.kind == "restored" for e in events)), 2.0)
        assert source.malformed == 1
    finally:
        emulator.close()
        source.close()


def test_motioncapture_mock_backend_delivers_frames():
    source = MotionCaptureSource("mock", connect_timeout_s=5.0)
    source.start()
    try:
        assert wait(lambda: source.frames > 3, 3.0)
    finally:
        source.close()
