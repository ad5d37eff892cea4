"""Channels and schemas of a session recording (MCAP).

The three high-rate channels (agent states at 100 Hz, references and setpoints at the control
rate) are binary: ROS 2 CDR with `ros2msg` schemas (`BINARY`), each message a batch of about
`SAMPLES_PER_MESSAGE` consecutive samples of every agent, arrays row-major (sample, agent,
axis); their values are int32 counts of `QUANTUM` of the SI unit (`to_counts`, `from_counts`):
they compress much better than floats. Everything else is JSON with JSON-schema schemas (`SCHEMAS`). Foxglove
well-known schemas are used where one fits, so Foxglove shows the swarm and the world without
plugins: `foxglove.PosesInFrame` for agent poses and `foxglove.SceneUpdate` for obstacles.
Our own schemas (prefix `gcs`) are documented in docs/recording.md. All positions are ENU
world [m], quaternions wxyz body->world in our own schemas (Foxglove's use x, y, z, w fields
by name).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs.recording.cdr import MessageDefinition

STATES = "/gcs/agents/state"
AGENTS = "/gcs/agents/meta"
REFERENCES = "/gcs/references"
SETPOINTS = "/gcs/setpoints"
COMMANDS = "/gcs/commands"
EVENTS = "/gcs/events"
WORLD = "/gcs/world"
CONFIG = "/gcs/config"
FOXGLOVE_POSES = "/foxglove/agents"
FOXGLOVE_SCENE = "/foxglove/world"

_NUMBERS: dict[str, Any] = {"type": "array", "items": {"type": "number"}}
_STRINGS: dict[str, Any] = {"type": "array", "items": {"type": "string"}}


SAMPLES_PER_MESSAGE = 10
"""Samples per message of a binary channel (0.1 s of states at 100 Hz): few, large records, so the per-record
cost of the MCAP writer is paid ten times less often. A flush writes a shorter batch."""

COUNTS_PER_UNIT = 100_000
QUANTUM = 1.0 / COUNTS_PER_UNIT
"""Value of one count of the int32 fields, in the field's SI unit (10 um, 1e-5 m/s, 1e-5 rad/s, 1e-5 N ...):
the precision of the recording (the JSON recordings before were rounded to the same), range +-21474 units."""
MISSING_COUNT = -(2**31)
"""The count written for NaN, an infinity or a value out of range; read back as NaN."""
_COUNT_LIMIT = 2**31 - 1


def to_counts(values: np.ndarray) -> np.ndarray:
    """SI values -> int32 counts of `QUANTUM` (rounded to nearest; NaN, inf, out of range -> `MISSING_COUNT`)."""
    scaled = np.rint(np.asarray(values, dtype=float) * COUNTS_PER_UNIT)
    if scaled.size == 0 or np.abs(scaled).max() < _COUNT_LIMIT:  # the usual case; max is NaN if any is NaN
        return scaled.astype("<i4")
    counts = np.full(scaled.shape, MISSING_COUNT, dtype="<i4")
    ok = np.abs(scaled) < _COUNT_LIMIT  # False for NaN and inf too
    counts[ok] = scaled[ok]
    return counts


def from_counts(counts: np.ndarray) -> np.ndarray:
    """int32 counts -> SI values (float64; `MISSING_COUNT` -> NaN)."""
    values = counts / COUNTS_PER_UNIT  # dividing by the integer gives the shortest decimal (1.91229, not ...0001)
    values[counts == MISSING_COUNT] = np.nan
    return values


_T = ("t", "float64", "server clock [s] of each sample, shape (T,)")
_IDS = ("ids", "string", "agent ids, shape (N,): column i of every array is agent ids[i]")

BINARY: dict[str, MessageDefinition] = {
    STATES: MessageDefinition(
        "gcs_msgs/msg/AgentStates",
        (
            _T,
            _IDS,
            ("flight_state_labels", "string", "name of each flight-state code"),
            ("flight_states", "uint8", "flight-state codes (index into flight_state_labels), shape (T, N)"),
            ("position", "int32", "[1e-5 m; ENU world], shape (T, N, 3)"),
            ("velocity", "int32", "[1e-5 m/s; ENU world], shape (T, N, 3)"),
            ("quaternion", "int32", "attitude w, x, y, z body->world [1e-5], shape (T, N, 4)"),
            ("body_rates", "int32", "[1e-5 rad/s; body FLU], shape (T, N, 3)"),
        ),
        "gcs agent states: T consecutive samples of N agents, arrays row-major (sample, agent, axis).",
    ),
    REFERENCES: MessageDefinition(
        "gcs_msgs/msg/References",
        (
            _T,
            _IDS,
            ("position", "int32", "[1e-5 m; ENU world], shape (T, N, 3)"),
            ("velocity", "int32", "[1e-5 m/s], shape (T, N, 3)"),
            ("acceleration", "int32", "[1e-5 m/s^2], shape (T, N, 3)"),
            ("yaw", "int32", "[1e-5 rad], shape (T, N)"),
        ),
        "gcs position-controller references: T consecutive control ticks of N agents, row-major.",
    ),
    SETPOINTS: MessageDefinition(
        "gcs_msgs/msg/Setpoints",
        (
            _T,
            _IDS,
            ("thrust", "int32", "collective thrust command [1e-5 N], shape (T, N)"),
            ("quaternion", "int32", "attitude setpoint w, x, y, z body->world [1e-5], shape (T, N, 4)"),
            ("acceleration", "int32", "acceleration setpoint [1e-5 m/s^2; ENU world], shape (T, N, 3)"),
        ),
        "gcs controller outputs: T consecutive control ticks of N agents, row-major.",
    ),
}
"""Binary channels: topic -> CDR message definition (schema encoding ros2msg, message encoding cdr)."""

AXES: dict[str, int] = {"position": 3, "velocity": 3, "acceleration": 3, "quaternion": 4, "body_rates": 3}
"""Trailing axis length of the (T, N, k) arrays of the binary channels (others are (T, N))."""


def sample_fields(topic: str) -> tuple[str, ...]:
    """The per-sample arrays of binary channel `topic`, in schema order: every numeric field but the times `t`."""
    return tuple(name for name, kind, _ in BINARY[topic].fields if kind != "string" and name != "t")


def _object(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": sorted(properties),
    }


SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    # JSON channels: topic -> (schema name, JSON schema).
    AGENTS: (
        "gcs.AgentsMeta",
        _object(
            "gcs.AgentsMeta",
            "Who the agents are: kind (physical/virtual), vehicle, mass [kg], collision radius [m].",
            {
                "t": {"type": "number"},
                "ids": _STRINGS,
                "kinds": _STRINGS,
                "vehicles": _STRINGS,
                "mass": _NUMBERS,
                "radius": _NUMBERS,
            },
        ),
    ),
    COMMANDS: (
        "gcs.OperatorCommand",
        _object(
            "gcs.OperatorCommand",
            "An operator command as received, where from, and its result per agent.",
            {
                "t": {"type": "number"},
                "source": {"type": "string"},
                "command": {"type": "object"},
                "result": {"type": "object"},
            },
        ),
    ),
    EVENTS: (
        "gcs.Event",
        _object(
            "gcs.Event",
            "Link, collision, state-transition and failsafe events.",
            {"t": {"type": "number"}, "kind": {"type": "string"}, "data": {"type": "object"}},
        ),
    ),
    WORLD: ("gcs.World", {"title": "gcs.World", "type": "object", "description": "The world file content."}),
    CONFIG: ("gcs.Config", {"title": "gcs.Config", "type": "object", "description": "The server settings."}),
    FOXGLOVE_POSES: (
        "foxglove.PosesInFrame",
        {
            "title": "foxglove.PosesInFrame",
            "type": "object",
            "properties": {
                "timestamp": {
                    "type": "object",
                    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
                },
                "frame_id": {"type": "string"},
                "poses": {"type": "array", "items": {"type": "object"}},
            },
        },
    ),
    FOXGLOVE_SCENE: (
        "foxglove.SceneUpdate",
        {
            "title": "foxglove.SceneUpdate",
            "type": "object",
            "properties": {
                "deletions": {"type": "array", "items": {"type": "object"}},
                "entities": {"type": "array", "items": {"type": "object"}},
            },
        },
    ),
}
