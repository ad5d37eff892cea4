"""Reading session recordings back, including files cut off by a crash.

`read_session` reads every message in file order with the MCAP stream reader, which does
not need the footer: a file whose writer died (kill -9) is read up to its last complete
chunk, and `SessionData.complete` says whether the footer was there. `recover_session`
rewrites such a file as a normal, indexed MCAP.

The binary channels (`schemas.BINARY`: states, references, setpoints) decode to batches:
dicts with `t` (T,), `ids` (N,) and arrays (T, N, ...) (float64); state batches carry
`flight_states` as labels (T, N). Files from before the binary channels (one JSON message
per sample) decode to the same batches of one sample.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from gcs.recording import cdr, schemas


class RecordingError(ValueError):
    """A recording that cannot be read; the message names the file."""


@dataclass
class SessionData:
    """Decoded messages of a session, per topic, in file order.

    Attributes:
        messages: topic -> list of (log time [s], decoded JSON payload).
        complete: the file ended with its footer (closed cleanly).
        last_time_s: log time of the last message read [s] (nan if none).
        error: why reading stopped early, '' when it did not.
    """

    path: Path
    messages: dict[str, list[tuple[float, Any]]] = field(default_factory=lambda: defaultdict(list))
    complete: bool = False
    last_time_s: float = float("nan")
    error: str = ""

    def payloads(self, topic: str) -> list[Any]:
        """Decoded messages of `topic` in file order (batches of samples on the binary channels)."""
        return [payload for _, payload in self.messages.get(topic, [])]

    def sample_times(self, topic: str) -> np.ndarray:
        """Times [s] of every sample of a binary channel (states, references, setpoints), in file order."""
        batches = [payload["t"] for payload in self.payloads(topic)]
        return np.concatenate(batches) if batches else np.zeros(0)

    def states(self) -> StateSeries:
        """The agent-state channel as arrays (the agent set must not change during the session)."""
        return StateSeries.from_payloads(self.path, self.payloads(schemas.STATES))

    def agents(self) -> dict[str, Any]:
        """The latest agents-meta message (ids, kinds, vehicles, mass, radius)."""
        payloads = self.payloads(schemas.AGENTS)
        if not payloads:
            raise RecordingError(f"{self.path}: no {schemas.AGENTS} message: who the agents are is unknown")
        return payloads[-1]


@dataclass(frozen=True)
class StateSeries:
    """Agent states over time, shapes (T, N, ...); `ids` (N,) in column order."""

    t: np.ndarray
    ids: tuple[str, ...]
    flight_states: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    body_rates: np.ndarray

    @staticmethod
    def from_payloads(path: Path, payloads: list[dict[str, Any]]) -> StateSeries:
        if not payloads:
            raise RecordingError(f"{path}: no agent states recorded")
        ids = tuple(payloads[0]["ids"])
        changed = next((i for i, p in enumerate(payloads) if tuple(p["ids"]) != ids), None)
        if changed is not None:
            raise RecordingError(f"{path}: the agent set changes at state message {changed}; read it per message")

        def joined(key: str) -> np.ndarray:
            return np.concatenate([p[key] for p in payloads])

        return StateSeries(
            t=joined("t"),
            ids=ids,
            flight_states=joined("flight_states"),
            position=joined("position"),
            velocity=joined("velocity"),
            quaternion=joined("quaternion"),
            body_rates=joined("body_rates"),
        )

    def at(self, t_s: float) -> int:
        """Index of the last sample at or before `t_s` (the first one before the start)."""
        return int(np.clip(np.searchsorted(self.t, t_s, side="right") - 1, 0, len(self.t) - 1))


def _records(path: Path) -> tuple[list[Any], bool, str]:
    """All records that could be read, whether the footer was reached, and the error that stopped it."""
    records: list[Any] = []
    error = ""
    with path.open("rb") as handle:
        try:
            for record in StreamReader(handle, skip_magic=False).records:
                records.append(record)
        except Exception as exc:  # a truncated chunk raises one of several mcap/struct/zstd errors
            error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    complete = any(isinstance(record, Footer) for record in records)
    return records, complete, error


def read_session(path: str | Path) -> SessionData:
    """Decode every message that can be read from a session file (complete or cut off)."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    records, complete, error = _records(path)
    if not records:
        raise RecordingError(f"{path}: not an MCAP file ({error or 'empty'})")
    data = SessionData(path=path, complete=complete, error="" if complete else error or "no footer")
    topics: dict[int, str] = {}
    binary: dict[int, bool] = {}
    for record in records:
        if isinstance(record, Channel):
            topics[record.id] = record.topic
            binary[record.id] = record.message_encoding == "cdr"
        elif isinstance(record, Message):
            t_s = record.log_time * 1e-9
            topic = topics[record.channel_id]
            if binary[record.channel_id]:
                payload = _decode_batch(path, topic, record.data)
            else:
                payload = orjson.loads(record.data)
                if topic in schemas.BINARY:  # a file from before the binary channels: one sample per message
                    payload = _json_sample_as_batch(payload)
            data.messages[topic].append((t_s, payload))
            data.last_time_s = t_s
    return data


def _decode_batch(path: Path, topic: str, data: bytes) -> dict[str, Any]:
    """A binary message as a batch: `t` (T,), `ids` (N,), arrays (T, N[, k]) float64, flight-state labels."""
    definition = schemas.BINARY.get(topic)
    if definition is None:
        raise RecordingError(f"{path}: binary messages on {topic}, which this version does not know")
    fields = cdr.decode(definition, data)
    t, ids = fields.pop("t"), fields.pop("ids")
    batch: dict[str, Any] = {"t": t.astype(float), "ids": ids}
    labels = fields.pop("flight_state_labels", None)
    shape = (len(t), len(ids))
    for name, values in fields.items():
        shaped = values.reshape(shape + ((schemas.AXES[name],) if name in schemas.AXES else ()))
        batch[name] = np.asarray(labels)[shaped] if name == "flight_states" else schemas.from_counts(shaped)
    return batch


def _json_sample_as_batch(payload: dict[str, Any]) -> dict[str, Any]:
    batch: dict[str, Any] = {"t": np.array([payload["t"]], dtype=float), "ids": payload["ids"]}
    for name, values in payload.items():
        if name not in ("t", "ids"):
            batch[name] = np.array([values]) if name == "flight_states" else np.array([values], dtype=float)
    return batch


@dataclass(frozen=True)
class RecoveryReport:
    """What `recover_session` found and wrote."""

    source: Path
    output: Path
    was_complete: bool
    messages: dict[str, int]
    first_time_s: float
    last_time_s: float
    reason: str

    def summary(self) -> str:
        total = sum(self.messages.values())
        lines = [
            f"{self.source}: {'complete' if self.was_complete else 'cut off'} ({self.reason or 'footer present'})",
            f"recovered {total} messages from {self.first_time_s:.3f} s to {self.last_time_s:.3f} s into {self.output}",
        ]
        lines += [f"  {topic}: {count}" for topic, count in sorted(self.messages.items())]
        return "\n".join(lines)


def recover_session(path: str | Path, output: str | Path) -> RecoveryReport:
    """Rewrite every readable message of `path` into a complete, indexed MCAP at `output`."""
    path, output = Path(path), Path(output)
    if path.resolve() == output.resolve():
        raise RecordingError(f"{path}: write the recovered file elsewhere (it is the input)")
    records, complete, error = _records(path)
    if not any(isinstance(r, Message) for r in records):
        raise RecordingError(f"{path}: no message could be read ({error or 'empty'})")
    counts: dict[str, int] = defaultdict(int)
    times: list[int] = []
    with output.open("wb") as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD)
        writer.start(profile="", library="gcs recover")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        topics: dict[int, str] = {}
        for record in records:
            if isinstance(record, Schema):
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                topics[record.id] = record.topic
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0), record.metadata
                )
            elif isinstance(record, Message):
                writer.add_message(
                    channel_ids[record.channel_id], record.log_time, record.data, record.publish_time, record.sequence
                )
                counts[topics[record.channel_id]] += 1
                times.append(record.log_time)
        writer.finish()
    return RecoveryReport(
        source=path,
        output=output,
        was_complete=complete,
        messages=dict(counts),
        first_time_s=min(times) * 1e-9,
        last_time_s=max(times) * 1e-9,
        reason="" if complete else error or "no footer",
    )
