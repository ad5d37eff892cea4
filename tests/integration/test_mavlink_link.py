"""Our MAVLink link against the PX4 emulator over real UDP on loopback (ephemeral ports)."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from gcs.mavlink_link.events import LinkEvent
from gcs.mavlink_link.link import LinkConfig, MavlinkLink
from gcs.mavlink_link.protocol import AUTO_LAND, AUTO_LOITER, MAV, OFFBOARD, new_codec, pack
from gcs.px4_emulator.emulator import EmulatorConfig, VehicleEmulator

pytestmark = pytest.mark.integration
SYSTEM_IDS = (1, 2, 3)
TAKEOFF_HEIGHT_M = 1.0
POSITION_TOLERANCE_M = 0.15


class Rig:
    """A link on an ephemeral udpin port and an emulator whose vehicles all send to it."""

    def __init__(self, count: int = 3, **emulator: object) -> None:
        self.link = MavlinkLink(LinkConfig(connections=["udpin:127.0.0.1:0"], heartbeat_timeout_s=1.5))
        self.port = self.link.connections[0].local_port
        self.events: list[LinkEvent] = []
        self.link.subscribe(self.events.append)
        self.link.start()
        config = EmulatorConfig(count=count, base_port=self.port, shared_port=True, **emulator)  # type: ignore[arg-type]
        self.emulator = VehicleEmulator(config).start()
        self.ids = tuple(range(1, count + 1))
        assert self.link.wait_for_vehicles(self.ids, 5.0), "vehicles did not appear"

    def close(self) -> None:
        self.emulator.close()
        self.link.close()

    def wait(self, condition, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.02)
        return False

    def take_off(self, height_m: float = TAKEOFF_HEIGHT_M) -> dict[int, np.ndarray]:
        homes = {s: self.link.snapshot(s).position_m for s in self.ids}
        for s in self.ids:
            self.link.set_position_target(s, homes[s], np.zeros(3), np.zeros(3), 0.0)
        assert all(self.link.arm(s).result(2.0).accepted for s in self.ids)
        assert all(self.link.start_offboard(s).result(3.0).accepted for s in self.ids)
        for s in self.ids:
            self.link.set_position_target(s, homes[s] + [0, 0, height_m], np.zeros(3), np.zeros(3), 0.0)
        return homes

    def near(self, targets: dict[int, np.ndarray]) -> bool:
        snaps = self.link.snapshots()
        return all(np.linalg.norm(snaps[s].position_m - t) < POSITION_TOLERANCE_M for s, t in targets.items())


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def test_fly_three_vehicles_takeoff_goal_land(rig: Rig):
    homes = rig.take_off()
    assert rig.wait(lambda: rig.near({s: homes[s] + [0, 0, TAKEOFF_HEIGHT_M] for s in rig.ids}), 8.0)
    goals = {s: homes[s] + [0.5, 1.0, TAKEOFF_HEIGHT_M] for s in rig.ids}
    for s in rig.ids:
        rig.link.set_position_target(s, goals[s], np.zeros(3), np.zeros(3), 0.0)
    assert rig.wait(lambda: rig.near(goals), 8.0)
    assert all(rig.link.snapshot(s).mode == OFFBOARD for s in rig.ids)
    assert all(rig.link.set_mode(s, AUTO_LAND).result(2.0).accepted for s in rig.ids)
    assert rig.wait(lambda: not any(v.armed for v in rig.link.snapshots().values()), 8.0), "did not land and disarm"
    assert all(rig.link.snapshot(s).position_m[2] < 0.05 for s in rig.ids)


def test_estop_force_disarm_acknowledged_by_all_within_100_ms(rig: Rig):
    homes = rig.take_off()
    airborne = rig.wait(lambda: all(rig.link.snapshot(s).position_m[2] > 0.5 for s in rig.ids), 10.0)
    assert airborne, {s: rig.link.snapshot(s).position_m.round(2).tolist() for s in rig.ids}
    start = time.monotonic()
    futures = [rig.link.estop(s) for s in rig.ids]
    results = [f.result(1.0) for f in futures]
    elapsed_s = time.monotonic() - start
    assert all(r.accepted for r in results), [r.result_name for r in results]
    assert elapsed_s < 0.100, f"acks took {elapsed_s * 1000:.1f} ms"
    assert rig.wait(lambda: all(not v.armed for v in rig.link.snapshots().values()), 2.0)
    assert rig.wait(lambda: all(rig.link.snapshot(s).position_m[2] < 0.05 for s in rig.ids), 3.0), "did not fall"
    assert homes


def test_setpoint_stream_stop_engages_failsafe_and_link_reports_it(rig: Rig):
    rig.take_off()
    assert rig.wait(lambda: all(rig.link.snapshot(s).position_m[2] > 0.5 for s in rig.ids), 6.0)
    rig.link.stop_setpoint_stream(1)
    assert rig.wait(lambda: rig.link.snapshot(1).mode == AUTO_LOITER, 3.0), rig.link.snapshot(1).mode_name
    assert rig.wait(lambda: any(e.kind == "offboard_lost" and e.system_id == 1 for e in rig.events), 1.0)
    assert any("offboard signal lost" in text for _, text in rig.link.snapshot(1).status_texts)
    assert rig.wait(lambda: rig.link.snapshot(1).mode == AUTO_LAND, 4.0)
    assert rig.link.snapshot(2).mode == OFFBOARD


def test_heartbeat_loss_reports_link_lost_within_3_s_and_recovery(rig: Rig):
    rig.emulator.set_link_down(1, True)  # system id 2
    cut = time.monotonic()
    assert rig.wait(lambda: not rig.link.snapshot(2).link_ok, 3.0)
    assert time.monotonic() - cut < 3.0
    assert any(e.kind == "link_lost" and e.system_id == 2 for e in rig.events)
    assert rig.link.snapshot(1).link_ok and rig.link.snapshot(3).link_ok
    rig.emulator.set_link_down(1, False)
    assert rig.wait(lambda: rig.link.snapshot(2).link_ok, 3.0)
    assert any(e.kind == "link_recovered" and e.system_id == 2 for e in rig.events)


def garbage_frames(rng: np.random.Generator) -> list[bytes]:
    codec = new_codec(7, 1)
    good = pack(codec, MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    wrong_length = bytearray(good)
    wrong_length[1] = 200
    return [
        rng.bytes(int(rng.integers(1, 300))),
        bytes(bad_crc),
        bytes(wrong_length),
        good[: len(good) // 2],
        bytes([0xFD]) + rng.bytes(40),
        bytes([0xFE, 9, 0, 1, 1, 0]) + rng.bytes(11),
    ]


def test_garbage_does_not_crash_or_stall_the_link(rig: Rig, garbage_seconds: float = 3.0):
    rng = np.random.default_rng(1)
    before = rig.link.connections[0].stats.by_type.get("HEARTBEAT", 0)
    stop = threading.Event()
    sent = [0]

    def blast() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            while not stop.is_set():
                for frame in garbage_frames(rng):
                    sock.sendto(frame, ("127.0.0.1", rig.port))
                    sent[0] += 1
                time.sleep(0.0005)

    thread = threading.Thread(target=blast, daemon=True)
    thread.start()
    time.sleep(garbage_seconds)
    # The link keeps working during the flood: commands are acknowledged, telemetry flows.
    assert rig.link.arm(1).result(2.0).accepted
    stop.set()
    thread.join()
    counts = rig.link.garbage_counts()
    assert counts["bad_frames"] + counts["truncated_frames"] > sent[0] // 4, (counts, sent)
    assert rig.link.connections[0].stats.by_type.get("HEARTBEAT", 0) > before
    assert all(rig.link.snapshot(s).link_ok for s in rig.ids)
    assert 7 not in rig.link.system_ids() or rig.link.snapshot(7) is not None


def test_signed_link_flies_and_rejects_unsigned_frames():
    key = "11" * 32
    link = MavlinkLink(LinkConfig(connections=["udpin:127.0.0.1:0"], signing_key_hex=key))
    link.start()
    port = link.connections[0].local_port
    try:
        with VehicleEmulator(EmulatorConfig(count=1, base_port=port, signing_key_hex=key)):
            assert link.wait_for_vehicles([1], 5.0)
            assert link.arm(1).result(2.0).accepted
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.sendto(pack(new_codec(9, 1), MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3)), ("127.0.0.1", port))
        time.sleep(0.3)
        assert 9 not in link.system_ids()
        assert link.connections[0].stats.bad_frames >= 1
    finally:
        link.close()


def _offboard_rig(**link: object) -> tuple[MavlinkLink, VehicleEmulator, list[LinkEvent]]:
    config = LinkConfig(connections=["udpin:127.0.0.1:0"], offboard_warmup_s=0.2, command_retry_interval_s=0.1,
                        command_retries=2, **link)  # type: ignore[arg-type]  # fmt: skip
    mavlink = MavlinkLink(config)
    events: list[LinkEvent] = []
    mavlink.subscribe(events.append)
    mavlink.start()
    emulator = VehicleEmulator(EmulatorConfig(count=1, base_port=mavlink.connections[0].local_port)).start()
    assert mavlink.wait_for_vehicles([1], 5.0)
    home = mavlink.snapshot(1).position_m
    mavlink.set_position_target(1, home, np.zeros(3), np.zeros(3), 0.0)
    assert mavlink.arm(1).result(2.0).accepted
    return mavlink, emulator, events


def test_unanswered_offboard_request_is_retried_until_accepted() -> None:
    mavlink, emulator, events = _offboard_rig(offboard_attempts=4, offboard_retry_interval_s=0.2)
    try:
        emulator.set_uplink_down(0, True)  # the first request (and its command retries) gets no answer
        future = mavlink.start_offboard(1)
        _wait_event(events, "offboard_retry", 3.0)
        retries = [e.detail for e in events if e.kind == "offboard_retry"]
        assert retries and "TIMEOUT (request 1/4)" in retries[0], retries
        emulator.set_uplink_down(0, False)
        result = future.result(5.0)
        assert result.accepted, result
        assert mavlink.snapshot(1).mode == OFFBOARD or _wait_mode(mavlink, OFFBOARD)
        assert any(e.kind == "offboard_accepted" for e in events)
        assert not any(e.kind == "offboard_failed" for e in events)
    finally:
        emulator.close()
        mavlink.close()


def test_offboard_requests_are_bounded_and_the_last_failure_is_reported() -> None:
    mavlink, emulator, events = _offboard_rig(offboard_attempts=2, offboard_retry_interval_s=0.1)
    try:
        emulator.set_uplink_down(0, True)
        result = mavlink.start_offboard(1).result(5.0)
        assert not result.accepted and result.result_name == "TIMEOUT", result
        kinds = [e.kind for e in events if e.kind.startswith("offboard")]
        assert kinds == ["offboard_retry", "offboard_failed"], kinds
        failed = next(e for e in events if e.kind == "offboard_failed")
        assert "request 2/2" in failed.detail, failed
    finally:
        emulator.close()
        mavlink.close()


def test_an_estop_cancels_pending_offboard_requests() -> None:
    mavlink, emulator, events = _offboard_rig(offboard_attempts=5, offboard_retry_interval_s=0.3)
    try:
        emulator.set_uplink_down(0, True)
        future = mavlink.start_offboard(1)
        _wait_event(events, "offboard_retry", 3.0)
        emulator.set_uplink_down(0, False)
        mavlink.estop(1)
        result = future.result(3.0)
        assert result.result_name == "SUPERSEDED", result
        assert mavlink.snapshot(1).mode != OFFBOARD
    finally:
        emulator.close()
        mavlink.close()


def _wait_event(events: list[LinkEvent], kind: str, timeout_s: float) -> None:
    """Until a link event of `kind` arrives or `timeout_s` passes (the caller asserts what it needs)."""
    deadline = time.monotonic() + timeout_s
    while not any(e.kind == kind for e in events) and time.monotonic() < deadline:
        time.sleep(0.02)


def _wait_mode(mavlink: MavlinkLink, mode: object, timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if mavlink.snapshot(1).mode == mode:
            return True
        time.sleep(0.02)
    return False
