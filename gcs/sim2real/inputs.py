"""Reading flight logs for the gap tool and grouping agents into flights (the file edge).

`load_flight_logs` reads DESIGN §8 CSVs and converts PX4 ULogs (`.ulg`, through
`gcs.recording.ulog_import`, the whole log with take-off and landing: the analysis finds the flight
samples from the data, not from PX4's land detector; they need the vehicle mass) and recorded MCAP sessions
(`.mcap`, every agent or the selected ones, through `gcs.recording.export`; the agents of
one session form one flight), so the analysis never sees anything but `FlightLog`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from gcs.flightlog import FlightLog, FlightLogError, UnanalysableFlightError, read_flight_log
from gcs.sim2real.diagnose import Unanalysed

CONVERTERS: dict[str, str] = {".ulg": "PX4 ULog", ".mcap": "MCAP session"}
"""Formats converted on the fly (suffix -> description)."""


def load_flight_logs(
    paths: Sequence[Path], *, mass_kg: float | None = None, agents: Sequence[str] | None = None
) -> list[FlightLog]:
    """Read each path as flight logs.

    Args:
        paths: flight-log CSVs, PX4 ULogs or MCAP sessions.
        mass_kg: vehicle mass [kg], required for ULogs (they do not record it).
        agents: agent ids to take from MCAP sessions (all agents when None).
    """
    logs = []
    for path in map(Path, paths):
        suffix = path.suffix.lower()
        if suffix == ".ulg":
            from gcs.recording.ulog_import import import_ulog

            if mass_kg is None:
                raise FlightLogError(f"{path}: a PX4 ULog does not record the vehicle mass; give --mass")
            logs.append(import_ulog(path, mass_kg=mass_kg).log)
        elif suffix == ".mcap":
            from gcs.recording.export import export_agent
            from gcs.recording.reader import read_session

            session = read_session(path)
            ids = list(agents) if agents else list(session.agents()["ids"])
            for agent_id in ids:
                log = export_agent(session, agent_id)
                logs.append(replace(log, meta={**log.meta, "flight": str(path)}))
        else:
            logs.append(read_flight_log(path))
    return logs


def load_analysable(
    paths: Sequence[Path], role: str, *, mass_kg: float | None = None, agents: Sequence[str] | None = None
) -> tuple[list[FlightLog], list[Unanalysed]]:
    """`load_flight_logs` path by path; a file holding no analysable flight (a bench ULog, one that
    never left the ground) is set aside with its reason instead of stopping the run. Bad input
    still raises `FlightLogError`."""
    logs: list[FlightLog] = []
    skipped: list[Unanalysed] = []
    for path in paths:
        try:
            logs.extend(load_flight_logs([path], mass_kg=mass_kg, agents=agents))
        except UnanalysableFlightError as error:
            skipped.append(Unanalysed(source=str(path), reason=str(error), role=role))
    return logs, skipped


def group_flights(logs: Sequence[FlightLog]) -> list[list[FlightLog]]:
    """Agents of one flight share the sidecar "flight" value; logs without one are flights of their own."""
    groups: dict[str, list[FlightLog]] = {}
    singles: list[list[FlightLog]] = []
    for log in logs:
        key = log.meta.get("flight")
        if key is None:
            singles.append([log])
        else:
            groups.setdefault(str(key), []).append(log)
    return [*groups.values(), *singles]


def split_halves(log: FlightLog) -> tuple[FlightLog, FlightLog]:
    """The first and the second half of a log in time, as two logs (one flight as its own fit and held-out data)."""
    middle = int(np.searchsorted(log.t, 0.5 * (log.t[0] + log.t[-1])))

    def part(rows: slice, label: str) -> FlightLog:
        def take(values: np.ndarray | None) -> np.ndarray | None:
            return None if values is None else values[rows]

        return replace(log, t=log.t[rows], position=log.position[rows], quaternion=log.quaternion[rows],
                       thrust=log.thrust[rows], velocity=take(log.velocity), body_rates=take(log.body_rates),
                       reference=take(log.reference), source=f"{log.source}[{label}]")

    return part(slice(0, middle), "first half"), part(slice(middle, None), "second half")
