"""Channels and JSON schemas of a session recording (MCAP, JSON message encoding).

Foxglove well-known schemas are used where one fits, so Foxglove shows the swarm and the
world without plugins: `foxglove.PosesInFrame` for agent poses and `foxglove.SceneUpdate`
for obstacles. Our own schemas (prefix `gcs.`) carry the full state arrays and are
documented in docs/recording.md. All positions are ENU world [m], quaternions wxyz
body->world in our own schemas (Foxglove's use x, y, z, w fields by name).
"""

from __future__ import annotations

from typing import Any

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

_NUMBER_ROWS: dict[str, Any] = {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}
_NUMBERS: dict[str, Any] = {"type": "array", "items": {"type": "number"}}
_STRINGS: dict[str, Any] = {"type": "array", "items": {"type": "string"}}


def _object(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": sorted(properties),
    }


SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    STATES: (
        "gcs.AgentStates",
        _object(
            "gcs.AgentStates",
            "States of all agents at one instant; row i of every array is agent ids[i].",
            {
                "t": {"type": "number", "description": "server clock [s]"},
                "ids": _STRINGS,
                "flight_states": _STRINGS,
                "position": _NUMBER_ROWS,
                "velocity": _NUMBER_ROWS,
                "quaternion": _NUMBER_ROWS,
                "body_rates": _NUMBER_ROWS,
            },
        ),
    ),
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
    REFERENCES: (
        "gcs.References",
        _object(
            "gcs.References",
            "Position-controller references of all agents.",
            {
                "t": {"type": "number"},
                "ids": _STRINGS,
                "position": _NUMBER_ROWS,
                "velocity": _NUMBER_ROWS,
                "acceleration": _NUMBER_ROWS,
                "yaw": _NUMBERS,
            },
        ),
    ),
    SETPOINTS: (
        "gcs.Setpoints",
        _object(
            "gcs.Setpoints",
            "Controller outputs: collective thrust [N], attitude (wxyz), acceleration setpoint [m/s^2].",
            {
                "t": {"type": "number"},
                "ids": _STRINGS,
                "thrust": _NUMBERS,
                "quaternion": _NUMBER_ROWS,
                "acceleration": _NUMBER_ROWS,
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
