"""`SessionRecorder`: one MCAP file per session, flushed at least every second.

The recorder is a thin adapter: the server hands it arrays, it encodes them as JSON
(orjson, numpy-aware) on the channels of `gcs.recording.schemas` and writes zstd chunks.
`flush()` closes the open chunk and pushes it to the OS, so a crash (even kill -9) loses
at most `flush_interval_s` of data: the stream reader of `gcs.recording.reader` recovers
every closed chunk of a file that has no footer.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import orjson
from mcap.writer import CompressionType, Writer

from gcs.recording import schemas
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

DEFAULT_FLUSH_INTERVAL_S = 1.0
POSITION_DECIMALS = 5
"""Recorded precision: 10 um for positions, 1e-5 for the rest: below any mocap noise."""
FOXGLOVE_POSE_PERIOD_S = 0.05
"""Foxglove's pose channel is decimated to 20 Hz; the full-rate state channel has everything."""
_JSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def _ns(t_s: float) -> int:
    return max(0, round(t_s * 1e9))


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

    def _write(self, topic: str, t_s: float, payload: dict[str, Any]) -> None:
        if self.closed:
            raise RuntimeError(f"{self.path}: recording is closed")
        stamp = _ns(t_s)
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=stamp,
            publish_time=stamp,
            data=orjson.dumps(payload, option=_JSON_OPTIONS),
            sequence=self._sequence,
        )
        self._sequence += 1
        self.message_count += 1
        if self._clock() - self._last_flush >= self._flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close the current chunk and hand it to the OS (survives a crash of this process)."""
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

    def record_states(self, t_s: float, ids: Sequence[str], flight_states: Sequence[str], state: QuadState) -> None:
        ids = list(ids)
        self._write(
            schemas.STATES,
            t_s,
            {
                "t": t_s,
                "ids": ids,
                "flight_states": list(flight_states),
                "position": state.position.round(POSITION_DECIMALS),
                "velocity": state.velocity.round(POSITION_DECIMALS),
                "quaternion": state.quaternion.round(POSITION_DECIMALS),
                "body_rates": state.body_rates.round(POSITION_DECIMALS),
            },
        )
        if t_s - self._last_pose_t >= FOXGLOVE_POSE_PERIOD_S:
            self._last_pose_t = t_s
            self._write(schemas.FOXGLOVE_POSES, t_s, _foxglove_poses(t_s, state))

    def record_references(self, t_s: float, ids: Sequence[str], reference: TrajectorySample) -> None:
        self._write(
            schemas.REFERENCES,
            t_s,
            {
                "t": t_s,
                "ids": list(ids),
                "position": reference.position.round(POSITION_DECIMALS),
                "velocity": reference.velocity.round(POSITION_DECIMALS),
                "acceleration": reference.acceleration.round(POSITION_DECIMALS),
                "yaw": np.asarray(reference.yaw, dtype=float).round(POSITION_DECIMALS),
            },
        )

    def record_setpoints(self, t_s: float, ids: Sequence[str], command: AttitudeTarget) -> None:
        self._write(
            schemas.SETPOINTS,
            t_s,
            {
                "t": t_s,
                "ids": list(ids),
                "thrust": command.thrust.round(POSITION_DECIMALS),
                "quaternion": command.quaternion.round(POSITION_DECIMALS),
                "acceleration": command.acceleration.round(POSITION_DECIMALS),
            },
        )

    def record_command(self, t_s: float, source: str, command: dict[str, Any], result: dict[str, Any]) -> None:
        self._write(schemas.COMMANDS, t_s, {"t": t_s, "source": source, "command": command, "result": result})

    def record_event(self, t_s: float, kind: str, data: dict[str, Any]) -> None:
        self._write(schemas.EVENTS, t_s, {"t": t_s, "kind": kind, "data": data})

    def close(self) -> None:
        """Write the summary and footer (a file closed this way needs no recovery)."""
        if self.closed:
            return
        self._writer.finish()
        self._stream.close()
        self.closed = True

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _foxglove_poses(t_s: float, state: QuadState) -> dict[str, Any]:
    # One vectorized pass to plain floats (x, y, z, qx, qy, qz, qw rows); only the dict shells are per agent.
    rows = np.concatenate([state.position, state.quaternion[:, [1, 2, 3, 0]]], axis=1).round(POSITION_DECIMALS)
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


def scene_entities(world: Any) -> list[dict[str, Any]]:
    """Obstacles of a `gcs.virtual_world.World` as Foxglove SceneEntity dicts (cylinders, cubes, spheres)."""
    colour = {"r": 0.55, "g": 0.45, "b": 0.35, "a": 0.9}
    identity = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    cylinders, cubes, spheres = [], [], []
    c = world.cylinders
    for i in range(len(c.radius_m)):
        height = float(c.z_max_m[i] - c.z_min_m[i])
        cylinders.append(
            {
                "pose": {
                    "position": {
                        "x": float(c.center_xy_m[i, 0]),
                        "y": float(c.center_xy_m[i, 1]),
                        "z": float(c.z_min_m[i]) + height / 2,
                    },
                    "orientation": identity,
                },
                "size": {"x": 2 * float(c.radius_m[i]), "y": 2 * float(c.radius_m[i]), "z": height},
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": colour,
            }
        )
    b = world.boxes
    for i in range(len(b.yaw_rad)):
        yaw = float(b.yaw_rad[i])
        cubes.append(
            {
                "pose": {
                    "position": dict(zip("xyz", map(float, b.center_m[i]), strict=True)),
                    "orientation": {"x": 0.0, "y": 0.0, "z": float(np.sin(yaw / 2)), "w": float(np.cos(yaw / 2))},
                },
                "size": dict(zip("xyz", map(float, 2 * b.half_size_m[i]), strict=True)),
                "color": colour,
            }
        )
    s = world.spheres
    for i in range(len(s.radius_m)):
        spheres.append(
            {
                "pose": {"position": dict(zip("xyz", map(float, s.center_m[i]), strict=True)), "orientation": identity},
                "size": {"x": 2 * float(s.radius_m[i]), "y": 2 * float(s.radius_m[i]), "z": 2 * float(s.radius_m[i])},
                "color": colour,
            }
        )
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
