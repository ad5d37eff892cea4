"""Session recording: what goes in comes back; a file cut off mid-chunk is recovered."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.recording import schemas
from gcs.recording.reader import RecordingError, read_session, recover_session
from gcs.recording.recorder import POSITION_DECIMALS, SessionRecorder
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

pytestmark = pytest.mark.unit

IDS = ["0", "1", "2"]


class FakeClock:
    """A wall clock the test advances (the recorder flushes on it)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _state(rng, n=3):
    q = rng.normal(size=(n, 4))
    return QuadState(
        position=rng.normal(size=(n, 3)),
        velocity=rng.normal(size=(n, 3)),
        quaternion=q / np.linalg.norm(q, axis=1, keepdims=True),
        body_rates=rng.normal(size=(n, 3)),
        rotor_speeds=np.zeros((n, 4)),
    )


def _record(path, rng, ticks, clock, dt=0.01):
    states = []
    with SessionRecorder(path, clock=clock) as recorder:
        recorder.record_config(0.0, {"world": "forest"})
        recorder.record_agents(
            0.0, IDS, ["physical", "virtual", "virtual"], ["nuswarm"] * 3, np.full(3, 0.195), np.full(3, 0.1)
        )
        for k in range(ticks):
            state = _state(rng)
            states.append(state)
            recorder.record_states(k * dt, IDS, ["hovering"] * 3, state)
            recorder.record_references(k * dt, IDS, TrajectorySample.hold(state.position))
            recorder.record_setpoints(
                k * dt,
                IDS,
                AttitudeTarget(
                    thrust=np.ones(3),
                    quaternion=state.quaternion,
                    body_rates=np.zeros((3, 3)),
                    acceleration=np.zeros((3, 3)),
                ),
            )
            clock.now += dt
        recorder.record_command(ticks * dt, "rest", {"action": "estop", "agents": IDS}, {"ok": True})
        recorder.record_event(ticks * dt, "estop", {"agents": IDS})
    return states


def test_round_trip_every_state(tmp_path, rng):
    path = tmp_path / "s.mcap"
    states = _record(path, rng, 200, FakeClock())
    session = read_session(path)
    assert session.complete and session.error == ""
    series = session.states()
    assert series.ids == tuple(IDS)
    assert series.position.shape == (200, 3, 3)
    np.testing.assert_allclose(series.t, np.arange(200) * 0.01, atol=1e-9)
    for k in (0, 57, 199):
        np.testing.assert_allclose(series.position[k], states[k].position, atol=10**-POSITION_DECIMALS)
        np.testing.assert_allclose(series.quaternion[k], states[k].quaternion, atol=10**-POSITION_DECIMALS)
    assert session.agents()["kinds"] == ["physical", "virtual", "virtual"]
    assert session.payloads(schemas.COMMANDS)[0]["command"]["action"] == "estop"
    assert session.payloads(schemas.EVENTS)[0]["kind"] == "estop"
    # Foxglove poses are decimated to 20 Hz and use x, y, z, w quaternion fields.
    poses = session.payloads(schemas.FOXGLOVE_POSES)
    assert 35 <= len(poses) <= 45
    tolerance = 10**-POSITION_DECIMALS / 2 + 1e-12  # rounded like the other channels
    for message in (poses[0], poses[len(poses) // 2]):
        k = round((message["timestamp"]["sec"] + message["timestamp"]["nsec"] * 1e-9) / 0.01)
        got = [[p["position"][a] for a in "xyz"] + [p["orientation"][a] for a in "wxyz"] for p in message["poses"]]
        want = np.concatenate([states[k].position, states[k].quaternion], axis=1)
        np.testing.assert_allclose(got, want, rtol=0, atol=tolerance)


def test_flushes_at_least_every_interval(tmp_path, rng):
    clock = FakeClock()
    path = tmp_path / "s.mcap"
    recorder = SessionRecorder(path, clock=clock, flush_interval_s=1.0)
    for k in range(350):  # 3.5 s of wall clock at 100 Hz
        recorder.record_states(k * 0.01, IDS, ["hovering"] * 3, _state(rng))
        clock.now += 0.01
    # Not closed: the file on disk is what a crash would leave.
    session = read_session(path)
    assert not session.complete
    assert session.last_time_s >= 3.5 - 1.0 - 0.02
    recorder.close()


def test_cut_off_file_is_recovered(tmp_path, rng):
    clock = FakeClock()
    path = tmp_path / "s.mcap"
    recorder = SessionRecorder(path, clock=clock, flush_interval_s=0.5)
    for k in range(300):
        recorder.record_states(k * 0.01, IDS, ["hovering"] * 3, _state(rng))
        clock.now += 0.01
    recorder.flush()
    size = path.stat().st_size
    with path.open("r+b") as handle:  # cut inside the last chunk, as a crash mid-write would
        handle.truncate(size - 3000)
    with pytest.raises(RecordingError):
        recover_session(path, path)
    report = recover_session(path, tmp_path / "fixed.mcap")
    assert not report.was_complete
    recovered = read_session(tmp_path / "fixed.mcap")
    assert recovered.complete
    count = report.messages[schemas.STATES]
    assert 250 <= count < 300  # the last (truncated) chunk is lost, everything before it is there
    np.testing.assert_allclose(recovered.states().t, np.arange(count) * 0.01, atol=1e-9)
    assert "cut off" in report.summary()


def test_not_an_mcap_is_rejected(tmp_path):
    bogus = tmp_path / "x.mcap"
    bogus.write_bytes(b"hello")
    with pytest.raises(RecordingError, match="not an MCAP"):
        read_session(bogus)
