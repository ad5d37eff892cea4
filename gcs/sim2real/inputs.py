"""Reading flight logs for the gap tool and grouping agents into flights (the file edge).

`load_flight_logs` is the hook for other formats: today it reads DESIGN §8 CSVs; PX4 ULog
(`.ulg`) and MCAP sessions will be converted here once their converters exist (a later
issue), so the analysis never sees anything but `FlightLog`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from gcs.flightlog import FlightLog, FlightLogError, read_flight_log

CONVERTERS: dict[str, str] = {".ulg": "PX4 ULog", ".mcap": "MCAP session"}
"""Formats with a converter still to come (suffix -> description)."""


def load_flight_logs(paths: Sequence[Path]) -> list[FlightLog]:
    """Read each path as a flight log; formats without a converter yet give a clear error."""
    logs = []
    for path in paths:
        suffix = Path(path).suffix.lower()
        if suffix in CONVERTERS:
            raise FlightLogError(
                f"{path}: {CONVERTERS[suffix]} input needs its converter to the flight-log CSV (not available yet); "
                "convert to DESIGN §8 CSV first"
            )
        logs.append(read_flight_log(path))
    return logs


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
