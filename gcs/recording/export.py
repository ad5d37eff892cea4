"""One agent of a recorded session as a flight log (DESIGN §8) for the gap tool.

The time base is the agent-state channel; the commanded thrust and the references, which
the server sends at the control rate, are brought onto it by sample-and-hold (that is what
the vehicle flew with between two commands). Samples before the first setpoint are not
written, since the thrust command is unknown there.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs.flightlog import FlightLog
from gcs.recording import schemas
from gcs.recording.reader import RecordingError, SessionData


def _column(batches: list[dict[str, Any]], agent_id: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    """Times (K,) and values (K, ...) of one agent's `key` in the batches (`t` (T,), `key` (T, N, ...)) that
    include the agent."""
    times, values = [], []
    for batch in batches:
        ids = batch["ids"]
        if agent_id in ids:
            times.append(batch["t"])
            values.append(batch[key][:, ids.index(agent_id)])
    if not times:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(times), np.concatenate(values)


def _hold(source_t: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    index = np.searchsorted(source_t, t, side="right") - 1
    return values[np.clip(index, 0, len(source_t) - 1)]


def export_agent(session: SessionData, agent_id: str) -> FlightLog:
    """The flight log of `agent_id` in `session`."""
    path = session.path
    meta = session.agents()
    if agent_id not in meta["ids"]:
        raise RecordingError(f"{path}: no agent {agent_id!r}; agents: {', '.join(meta['ids'])}")
    column = meta["ids"].index(agent_id)
    states = session.payloads(schemas.STATES)
    t, position = _column(states, agent_id, "position")
    if t.size < 2:
        raise RecordingError(f"{path}: agent {agent_id!r} has {t.size} recorded state(s)")
    _, velocity = _column(states, agent_id, "velocity")
    _, quaternion = _column(states, agent_id, "quaternion")
    _, body_rates = _column(states, agent_id, "body_rates")
    setpoints = session.payloads(schemas.SETPOINTS)
    thrust_t, thrust = _column(setpoints, agent_id, "thrust")
    if thrust_t.size == 0:
        raise RecordingError(f"{path}: agent {agent_id!r} has no recorded setpoints, so no thrust command")
    keep = t >= thrust_t[0]
    references = session.payloads(schemas.REFERENCES)
    ref_t, ref_position = _column(references, agent_id, "position")
    reference = None
    if ref_t.size:
        _, ref_velocity = _column(references, agent_id, "velocity")
        _, ref_acceleration = _column(references, agent_id, "acceleration")
        _, ref_yaw = _column(references, agent_id, "yaw")
        keep &= t >= ref_t[0]
        reference = np.concatenate(
            [
                _hold(ref_t, ref_position, t[keep]),
                _hold(ref_t, ref_velocity, t[keep]),
                _hold(ref_t, ref_acceleration, t[keep]),
                _hold(ref_t, ref_yaw, t[keep])[:, None],
            ],
            axis=1,
        )
    quaternion = quaternion[keep]
    quaternion /= np.linalg.norm(quaternion, axis=1, keepdims=True)  # undo the recorded rounding
    return FlightLog(
        t=t[keep],
        position=position[keep],
        quaternion=quaternion,
        thrust=_hold(thrust_t, thrust, t[keep]),
        velocity=velocity[keep],
        body_rates=body_rates[keep],
        reference=reference,
        meta={
            "mass": float(meta["mass"][column]),
            "vehicle": meta["vehicles"][column],
            "agent_id": agent_id,
            "kind": meta["kinds"][column],
            "source": str(path),
            "converter": "gcs export",
        },
        source=str(path),
    )
