"""`SessionRecorder`: one MCAP file per session, flushed at least every second.

The recorder is a thin adapter: the server hands it arrays. The high-rate channels (agent
states, references, setpoints) are collected into batches of `schemas.SAMPLES_PER_MESSAGE`
samples and written as binary CDR messages (`gcs.recording.cdr`: whole numpy arrays, no
per-value work); everything else is JSON (orjson). Chunks are zstd-compressed.
`flush()` writes the open batches, closes the open chunk and pushes it to the OS, so a crash
(even kill -9) loses at most `flush_interval_s` of data: the stream reader of
`gcs.recording.reader` recovers every closed chunk of a file that has no footer.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import orjson
from mcap.writer import CompressionType, Writer

from gcs.agents.state_machine import FlightState
from gcs.recording import cdr, schemas
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

DEFAULT_FLUSH_INTERVAL_S = 1.0
POSITION_DECIMALS = 5
"""Recorded precision: values are rounded to 1e-5 of their unit (10 um for positions; `schemas.QUANTUM`), the
Foxglove poses too. Below any mocap noise."""
FOXGLOVE_POSE_PERIOD_S = 0.1
"""Foxglove's pose channel is decimated to 10 Hz (it is for viewing); the state channel has every sample."""
FLIGHT_STATE_LABELS = tuple(state.label for state in sorted(FlightState))
"""Flight-state code -> label, as written in every state message."""
_CODE_OF_LABEL = {label: code for code, label in enumerate(FLIGHT_STATE_LABELS)}
_JSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY
_COUNTS = cdr.dtype_of("int32")


def _ns(t_s: float) -> int:
    return max(0, round(t_s * 1e9))


class _Batch:
    """Samples of one binary channel not written yet, in pieces of one or more samples of the same agents
    (own copies, in the channel's dtypes)."""

    def __init__(self, definition: cdr.MessageDefinition) -> None:
        self.dtypes = {name: cdr.dtype_of(kind) for name, kind, _ in definition.fields if kind != "string"}
        self.fields_in = sorted(set(self.dtypes) - {"t"})
        self.count = 0
        self.ids: Sequence[str] = ()
        self.pieces: list[dict[str, np.ndarray]] = []

    def fits(self, ids: Sequence[str]) -> bool:
        return not self.count or ids is self.ids or list(ids) == list(self.ids)

    def add(self, t_s: np.ndarray, ids: Sequence[str], fields: dict[str, np.ndarray]) -> None:
        if not self.count:
            self.ids = ids
        # Copies (the caller may reuse its arrays) in the written dtypes; shapes are checked by the reader's reshape.
        piece = {name: schemas.to_counts(value) if self.dtypes[name] == _COUNTS else np.array(value, self.dtypes[name])
                 for name, value in fields.items()}
        piece["t"] = np.array(t_s, dtype=float).reshape(-1)
        self.pieces.append(piece)
        self.count += len(piece["t"])

    def take(self) -> tuple[np.ndarray, Sequence[str], dict[str, np.ndarray]]:
        pieces = self.pieces
        fields = {name: np.concatenate([p[name] for p in pieces]) if len(pieces) > 1 else pieces[0][name]
                  for name in pieces[0]}
        self.count, self.pieces = 0, []
        return fields.pop("t"), self.ids, fields


class SessionRecorder:
    """Writes one session; every `record_*` call takes the server-clock time `t_s` [s].

    Args:
        path: the .mcap file to create (its folder is created).
        flush_interval_s: longest time between two flushes [s].
        clock: monotonic wall clock [s] deciding when to flush (injected for tests).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if flush_interval_s <= 0:
            raise ValueError(f"flush_interval_s must be positive, got {flush_interval_s}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream: BinaryIO = self.path.open("wb")
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="gcs")
        self._channels: dict[str, int] = {}
        for topic, (name, schema) in schemas.SCHEMAS.items():
            schema_id = self._writer.register_schema(name=name, encoding="jsonschema", data=orjson.dumps(schema))
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schema_id
            )
        for topic, definition in schemas.BINARY.items():
            schema_id = self._writer.register_schema(
                name=definition.name, encoding="ros2msg", data=definition.text.encode()
            )
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schema_id
            )
        self._batches = {topic: _Batch(definition) for topic, definition in schemas.BINARY.items()}
        self._encoded_ids: tuple[Sequence[str], bytes] = ((), cdr.encode_strings([]))
        self._labels = cdr.encode_strings(FLIGHT_STATE_LABELS)
        self._clock = clock
        self._flush_interval_s = flush_interval_s
        self._last_flush = clock()
        self._last_pose_t = -np.inf
        self._sequence = 0
        self.message_count = 0
        self.closed = False

    @property
    def flush_interval_s(self) -> float:
        """Longest time between two flushes [s]."""
        return self._flush_interval_s

    def _add(self, topic: str, t_s: float, data: bytes) -> None:
        if self.closed:
            raise RuntimeError(f"{self.path}: recording is closed")
        stamp = _ns(t_s)
        self._writer.add_message(
            channel_id=self._channels[topic], log_time=stamp, publish_time=stamp, data=data, sequence=self._sequence
        )
        self._sequence += 1
        self.message_count += 1

    def _maybe_flush(self) -> None:
        if self._clock() - self._last_flush >= self._flush_interval_s:
            self.flush()

    def _write(self, topic: str, t_s: float, payload: dict[str, Any]) -> None:
        self._add(topic, t_s, orjson.dumps(payload, option=_JSON_OPTIONS))
        self._maybe_flush()

    def record_samples(
        self, topic: str, t_s: np.ndarray, ids: Sequence[str], fields: dict[str, np.ndarray]
    ) -> None:
        """T samples of a binary channel (`schemas.BINARY`) at once: times `t_s` (T,) [s], the agents `ids` (N,)
        and every field of the channel but `t` and `ids` as an array (T, N, ...) (flight states as `FlightState`
        codes). Batched: written when at least `schemas.SAMPLES_PER_MESSAGE` samples are pending (or the agents
        change, or at a flush)."""
        if self.closed:
            raise RuntimeError(f"{self.path}: recording is closed")
        batch = self._batches[topic]
        if sorted(fields) != batch.fields_in:
            raise ValueError(f"{topic}: fields {', '.join(sorted(fields))}; expected {', '.join(batch.fields_in)}")
        if topic == schemas.STATES:
            self._poses(np.reshape(t_s, -1), fields["position"], fields["quaternion"])
        if not batch.fits(ids):
            self._write_batch(topic)
        batch.add(t_s, ids, fields)
        if batch.count >= schemas.SAMPLES_PER_MESSAGE:
            self._write_batch(topic)
        self._maybe_flush()

    def _poses(self, t_s: np.ndarray, position: np.ndarray, quaternion: np.ndarray) -> None:
        """The Foxglove pose channel, decimated to `FOXGLOVE_POSE_PERIOD_S`."""
        for i, t in enumerate(t_s.tolist()):
            if t - self._last_pose_t >= FOXGLOVE_POSE_PERIOD_S - 1e-9:
                self._last_pose_t = t
                self._add(schemas.FOXGLOVE_POSES, t, orjson.dumps(_foxglove_poses(t, position[i], quaternion[i])))

    def _write_batch(self, topic: str) -> None:
        batch = self._batches[topic]
        if not batch.count:
            return
        t, ids, fields = batch.take()
        if ids is not self._encoded_ids[0]:
            self._encoded_ids = (ids, cdr.encode_strings(list(ids)))
        values: dict[str, Any] = {"t": t, "ids": self._encoded_ids[1], **fields}
        if topic == schemas.STATES:
            values["flight_state_labels"] = self._labels
        # The message is logged at its last sample, when the batch was complete.
        self._add(topic, float(t[-1]), cdr.encode(schemas.BINARY[topic], values))

    def flush(self) -> None:
        """Write the open batches, close the current chunk and hand it to the OS (survives a crash of this process)."""
        for topic in self._batches:
            self._write_batch(topic)
        self._writer.flush()
        self._stream.flush()
        self._last_flush = self._clock()

    def record_config(self, t_s: float, config: dict[str, Any]) -> None:
        self._write(schemas.CONFIG, t_s, config)

    def record_world(self, t_s: float, world: dict[str, Any], scene_entities: list[dict[str, Any]]) -> None:
        """The world file content, and the same world as a Foxglove SceneUpdate."""
        self._write(schemas.WORLD, t_s, world)
        self._write(schemas.FOXGLOVE_SCENE, t_s, {"deletions": [], "entities": scene_entities})

    def record_agents(
        self,
        t_s: float,
        ids: Sequence[str],
        kinds: Sequence[str],
        vehicles: Sequence[str],
        mass_kg: np.ndarray,
        radius_m: np.ndarray,
    ) -> None:
        self._write(
            schemas.AGENTS,
            t_s,
            {
                "t": t_s,
                "ids": list(ids),
                "kinds": list(kinds),
                "vehicles": list(vehicles),
                "mass": mass_kg,
                "radius": radius_m,
            },
        )

    def record_states(
        self, t_s: float, ids: Sequence[str], flight_states: Sequence[str] | np.ndarray, state: QuadState
    ) -> None:
        """One sample of every agent's state; `flight_states` (N,) are labels or `FlightState` codes."""
        codes = np.asarray(flight_states)
        if codes.dtype.kind in "UO":
            codes = np.array([_CODE_OF_LABEL[str(label)] for label in codes])
        self.record_samples(schemas.STATES, np.array([t_s]), ids, {
            "flight_states": codes[None],
            "position": state.position[None],
            "velocity": state.velocity[None],
            "quaternion": state.quaternion[None],
            "body_rates": state.body_rates[None],
        })

    def record_references(self, t_s: float, ids: Sequence[str], reference: TrajectorySample) -> None:
        self.record_samples(schemas.REFERENCES, np.array([t_s]), ids, {
            "position": reference.position[None],
            "velocity": reference.velocity[None],
            "acceleration": reference.acceleration[None],
            "yaw": np.broadcast_to(np.asarray(reference.yaw, dtype=float), (1, len(ids))),
        })

    def record_setpoints(self, t_s: float, ids: Sequence[str], command: AttitudeTarget) -> None:
        self.record_samples(schemas.SETPOINTS, np.array([t_s]), ids, {
            "thrust": command.thrust[None],
            "quaternion": command.quaternion[None],
            "acceleration": command.acceleration[None],
        })

    def record_command(self, t_s: float, source: str, command: dict[str, Any], result: dict[str, Any]) -> None:
        self._write(schemas.COMMANDS, t_s, {"t": t_s, "source": source, "command": command, "result": result})

    def record_event(self, t_s: float, kind: str, data: dict[str, Any]) -> None:
        self._write(schemas.EVENTS, t_s, {"t": t_s, "kind": kind, "data": data})

    def close(self) -> None:
        """Write the open batches, the summary and the footer (a file closed this way needs no recovery)."""
        if self.closed:
            return
        for topic in self._batches:
            self._write_batch(topic)
        self._writer.finish()
        self._stream.close()
        self.closed = True

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _foxglove_poses(t_s: float, position: np.ndarray, quaternion: np.ndarray) -> dict[str, Any]:
    """A `foxglove.PosesInFrame` of positions (N, 3) and quaternions wxyz (N, 4)."""
    # One vectorized pass to plain floats (x, y, z, qx, qy, qz, qw rows); only the dict shells are per agent.
    rows = np.concatenate([position, quaternion[:, [1, 2, 3, 0]]], axis=1).round(POSITION_DECIMALS)
    poses = [
        {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}
        for x, y, z, qx, qy, qz, qw in rows.tolist()
    ]
    stamp = _ns(t_s)
    return {
        "timestamp": {"sec": stamp // 1_000_000_000, "nsec": stamp % 1_000_000_000},
        "frame_id": "world",
        "poses": poses,
    }


_OBSTACLE_COLOUR = {"r": 0.55, "g": 0.45, "b": 0.35, "a": 0.9}
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def _xyz(values: Any) -> dict[str, float]:
    return dict(zip("xyz", map(float, values), strict=True))


def _primitive(position_m: Any, orientation: dict[str, float], size_m: Any, **extra: Any) -> dict[str, Any]:
    """One Foxglove primitive (pose, size, colour) of an obstacle."""
    pose = {"position": _xyz(position_m), "orientation": orientation}
    return {"pose": pose, "size": _xyz(size_m), **extra, "color": _OBSTACLE_COLOUR}


def _cylinders(c: Any) -> list[dict[str, Any]]:
    rows = []
    for i in range(len(c.radius_m)):
        height = float(c.z_max_m[i] - c.z_min_m[i])
        centre = (c.center_xy_m[i, 0], c.center_xy_m[i, 1], float(c.z_min_m[i]) + height / 2)
        diameter = 2 * float(c.radius_m[i])
        rows.append(_primitive(centre, _IDENTITY, (diameter, diameter, height), bottom_scale=1.0, top_scale=1.0))
    return rows


def _cubes(b: Any) -> list[dict[str, Any]]:
    rows = []
    for i in range(len(b.yaw_rad)):
        yaw = float(b.yaw_rad[i])
        turn = {"x": 0.0, "y": 0.0, "z": float(np.sin(yaw / 2)), "w": float(np.cos(yaw / 2))}
        rows.append(_primitive(b.center_m[i], turn, 2 * b.half_size_m[i]))
    return rows


def _spheres(s: Any) -> list[dict[str, Any]]:
    return [_primitive(s.center_m[i], _IDENTITY, [2 * float(s.radius_m[i])] * 3) for i in range(len(s.radius_m))]


def scene_entities(world: Any) -> list[dict[str, Any]]:
    """Obstacles of a `gcs.virtual_world.World` as Foxglove SceneEntity dicts (cylinders, cubes, spheres)."""
    cubes, spheres, cylinders = _cubes(world.boxes), _spheres(world.spheres), _cylinders(world.cylinders)
    return [
        {
            "timestamp": {"sec": 0, "nsec": 0},
            "frame_id": "world",
            "id": "obstacles",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": True,
            "metadata": [],
            "arrows": [],
            "cubes": cubes,
            "spheres": spheres,
            "cylinders": cylinders,
            "lines": [],
            "triangles": [],
            "texts": [],
            "models": [],
        }
    ]
