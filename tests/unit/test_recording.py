"""Session recording: what goes in comes back; a file cut off mid-chunk is recovered."""

from __future__ import annotations

import numpy as np
import orjson
import pytest
from mcap.writer import Writer

from gcs.recording import cdr, schemas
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
    assert series.flight_states[0].tolist() == ["hovering"] * 3
    # The binary channels hold batches of SAMPLES_PER_MESSAGE samples: few, large messages (a flush, here every
    # second, writes a shorter one).
    batches = [len(batch["t"]) for batch in session.payloads(schemas.STATES)]
    assert max(batches) == schemas.SAMPLES_PER_MESSAGE and len(batches) <= 200 // schemas.SAMPLES_PER_MESSAGE + 2
    assert len(session.sample_times(schemas.SETPOINTS)) == 200
    np.testing.assert_allclose(session.payloads(schemas.SETPOINTS)[-1]["thrust"], 1.0)
    # Foxglove poses are decimated to 10 Hz and use x, y, z, w quaternion fields.
    poses = session.payloads(schemas.FOXGLOVE_POSES)
    assert 18 <= len(poses) <= 22
    tolerance = 10**-POSITION_DECIMALS / 2 + 1e-12  # rounded like the other channels
    for message in (poses[0], poses[len(poses) // 2]):
        k = round((message["timestamp"]["sec"] + message["timestamp"]["nsec"] * 1e-9) / 0.01)
        got = [[p["position"][a] for a in "xyz"] + [p["orientation"][a] for a in "wxyz"] for p in message["poses"]]
        want = np.concatenate([states[k].position, states[k].quaternion], axis=1)
        np.testing.assert_allclose(got, want, rtol=0, atol=tolerance)


def test_binary_channels_decode_with_a_standard_ros2_decoder(tmp_path, rng):
    """The CDR channels are ordinary ROS 2 messages: a generic decoder reads them from their ros2msg schema."""
    mcap_ros2_decoder = pytest.importorskip("mcap_ros2.decoder")
    from mcap.reader import make_reader

    path = tmp_path / "s.mcap"
    states = _record(path, rng, 25, FakeClock())
    with path.open("rb") as handle:
        reader = make_reader(handle, decoder_factories=[mcap_ros2_decoder.DecoderFactory()])
        batches = [m for _, _, _, m in reader.iter_decoded_messages(topics=[schemas.STATES])]
    assert [len(b.t) for b in batches] == [10, 10, 5]
    first = batches[0]
    assert first.ids == IDS and first.flight_state_labels[first.flight_states[0]] == "hovering"
    # int32 counts of QUANTUM (10 um for positions)
    position = np.reshape(first.position, (10, 3, 3))[4] * schemas.QUANTUM
    np.testing.assert_allclose(position, states[4].position, rtol=0, atol=schemas.QUANTUM / 2 + 1e-12)


def test_cdr_round_trip_and_alignment():
    definition = cdr.MessageDefinition(
        "gcs_msgs/msg/Test", (("a", "uint8", ""), ("b", "float64", ""), ("c", "string", ""), ("d", "float32", "")), "x"
    )
    values = {"a": np.array([1, 2, 3]), "b": np.array([0.5, -2.0]), "c": ["7", "abc"], "d": np.zeros(0)}
    data = cdr.encode(definition, values)
    # after the header: a count (0-4), uint8[3] (4-7), pad, a count (8-12), pad to 16, float64[2] (16-32)
    assert data[:4] == cdr.ENCAPSULATION and np.frombuffer(data[4 + 16:4 + 32], "<f8").tolist() == [0.5, -2.0]
    decoded = cdr.decode(definition, data)
    assert decoded["a"].tolist() == [1, 2, 3] and decoded["b"].tolist() == [0.5, -2.0]
    assert decoded["c"] == ["7", "abc"] and decoded["d"].size == 0
    assert "float64[] b" in definition.text
    with pytest.raises(ValueError, match="element type"):
        cdr.MessageDefinition("x/msg/Y", (("a", "int7", ""),), "")


def test_old_json_state_messages_still_read(tmp_path):
    """Files written before the binary channels (one JSON message per state sample) read as batches of one."""
    path = tmp_path / "old.mcap"
    with path.open("wb") as handle:
        writer = Writer(handle)
        writer.start(profile="", library="gcs")
        schema = writer.register_schema(name="gcs.AgentStates", encoding="jsonschema", data=b"{}")
        channel = writer.register_channel(topic=schemas.STATES, message_encoding="json", schema_id=schema)
        for k in range(3):
            payload = {"t": k * 0.01, "ids": IDS, "flight_states": ["hovering"] * 3, "position": [[k, 0, 1]] * 3,
                       "velocity": [[0, 0, 0]] * 3, "quaternion": [[1, 0, 0, 0]] * 3, "body_rates": [[0, 0, 0]] * 3}
            writer.add_message(channel, round(k * 1e7), orjson.dumps(payload), round(k * 1e7))
        writer.finish()
    series = read_session(path).states()
    assert series.position.shape == (3, 3, 3) and series.position[2, 0].tolist() == [2.0, 0.0, 1.0]
    assert series.flight_states[1].tolist() == ["hovering"] * 3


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
    assert report.messages[schemas.STATES] == len(recovered.payloads(schemas.STATES))
    count = len(recovered.sample_times(schemas.STATES))
    assert 250 <= count < 300  # the last (truncated) chunk is lost, everything before it is there
    np.testing.assert_allclose(recovered.states().t, np.arange(count) * 0.01, atol=1e-9)
    assert "cut off" in report.summary()


def test_not_an_mcap_is_rejected(tmp_path):
    bogus = tmp_path / "x.mcap"
    bogus.write_bytes(b"hello")
    with pytest.raises(RecordingError, match="not an MCAP"):
        read_session(bogus)


def test_samples_in_batches_and_wrong_fields(tmp_path, rng):
    """`record_samples` takes several samples at once; they read back as if written one by one."""
    path = tmp_path / "s.mcap"
    states = [_state(rng) for _ in range(7)]
    with SessionRecorder(path) as recorder:
        for start, stop in ((0, 4), (4, 7)):
            part = states[start:stop]
            recorder.record_samples(schemas.STATES, np.arange(start, stop) * 0.01, IDS, {
                "flight_states": np.full((stop - start, 3), 3),
                **{name: np.stack([getattr(s, name) for s in part])
                   for name in ("position", "velocity", "quaternion", "body_rates")},
            })
        with pytest.raises(ValueError, match="expected"):
            recorder.record_samples(schemas.SETPOINTS, np.zeros(1), IDS, {"thrust": np.zeros((1, 3))})
    series = read_session(path).states()
    np.testing.assert_allclose(series.t, np.arange(7) * 0.01)
    np.testing.assert_allclose(series.velocity, np.stack([s.velocity for s in states]), rtol=0,
                               atol=schemas.QUANTUM / 2 + 1e-12)
    assert series.flight_states[6].tolist() == ["hovering"] * 3


def test_counts_keep_nan_and_out_of_range_as_nan():
    values = np.array([1.234564, -0.000004, np.nan, np.inf, 3e5, -21474.0])
    back = schemas.from_counts(schemas.to_counts(values))
    np.testing.assert_array_equal(back[[0, 1, 5]], [1.23456, -0.0, -21474.0])
    assert np.isnan(back[2:5]).all()
    assert repr(float(schemas.from_counts(schemas.to_counts(np.array([1.91229])))[0])) == "1.91229"
