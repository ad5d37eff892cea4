"""Flight-log CSV (DESIGN §8): the one format outside data is converted to for the gap tool.

One CSV per flight and agent, header row, time strictly increasing:
`t` [s]; `px, py, pz` [m; ENU]; `qw, qx, qy, qz` body(FLU)->world; `thrust` [N] commanded
collective thrust; optional `vx, vy, vz` [m/s], `wx, wy, wz` [rad/s; body],
`sp_px .. sp_az, sp_yaw` references (any subset: absent reference columns are NaN). A sidecar
`<name>.json` holds at least `{"mass": kg}` and may hold `vehicle`, `rotor_radius` [m], `agent_id`.

Reading validates everything and raises `FlightLogError` naming the file and the column;
nothing is silently dropped or repaired.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REQUIRED_COLUMNS = ("t", "px", "py", "pz", "qw", "qx", "qy", "qz", "thrust")
VELOCITY_COLUMNS = ("vx", "vy", "vz")
BODY_RATE_COLUMNS = ("wx", "wy", "wz")
REFERENCE_COLUMNS = ("sp_px", "sp_py", "sp_pz", "sp_vx", "sp_vy", "sp_vz", "sp_ax", "sp_ay", "sp_az", "sp_yaw")
OPTIONAL_GROUPS = {"velocity": VELOCITY_COLUMNS, "body_rates": BODY_RATE_COLUMNS, "reference": REFERENCE_COLUMNS}

_QUATERNION_NORM_TOLERANCE = 1e-2
_MAX_PLAUSIBLE_POSITION_M = 5_000.0


class FlightLogError(ValueError):
    """A flight log that cannot be used as it is; the message names the file and the column."""


class UnanalysableFlightError(FlightLogError):
    """A well-formed log that holds no flight the gap analysis can use (a bench log, a vehicle that
    never left the ground, a vehicle the multicopter thrust model does not describe).

    Not a mistake in the input: `gcs gap diagnose` reports such logs under "unanalysed" with this
    message as the reason and analyses the others, where bad input (`FlightLogError`) stops it.
    """


@dataclass(frozen=True)
class FlightLog:
    """One agent's flight. Arrays are (T,) or (T, k); optional groups are None when absent.

    Attributes:
        t: time [s], strictly increasing, shape (T,).
        position: [m; ENU], (T, 3).
        quaternion: wxyz body->world, (T, 4).
        thrust: commanded collective thrust [N], (T,).
        velocity: [m/s; ENU], (T, 3) or None.
        body_rates: [rad/s; FLU], (T, 3) or None.
        reference: columns sp_px..sp_yaw, (T, 10) or None; a column the log does not have is NaN
            (references are optional and only some consumers need all of them).
        meta: the sidecar JSON (at least "mass" [kg]).
    """

    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    thrust: np.ndarray
    velocity: np.ndarray | None = None
    body_rates: np.ndarray | None = None
    reference: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    @property
    def mass(self) -> float:
        return float(self.meta["mass"])

    @property
    def agent_id(self) -> str | None:
        value = self.meta.get("agent_id")
        return None if value is None else str(value)

    def __len__(self) -> int:
        return int(self.t.shape[0])


def sidecar_path(csv_path: str | Path) -> Path:
    path = Path(csv_path)
    return path.with_suffix(".json")


def write_flight_log(path: str | Path, log: FlightLog) -> Path:
    """Write `log` as CSV plus its sidecar JSON; returns the CSV path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns: list[str] = list(REQUIRED_COLUMNS)
    blocks = [log.t[:, None], log.position, log.quaternion, log.thrust[:, None]]
    for group, names in OPTIONAL_GROUPS.items():
        values = getattr(log, group)
        if values is not None:
            present = [i for i in range(len(names)) if not np.all(np.isnan(values[:, i]))]
            columns.extend(names[i] for i in present)
            blocks.append(values[:, present])
    table = np.concatenate(blocks, axis=1)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows([[repr(float(v)) for v in row] for row in table])
    if "mass" not in log.meta:
        raise FlightLogError(f"{path}: the sidecar needs 'mass' [kg]")
    sidecar_path(path).write_text(json.dumps(log.meta, indent=2, sort_keys=True) + "\n")
    return path


def read_flight_log(path: str | Path) -> FlightLog:
    """Read and validate a flight-log CSV and its sidecar JSON."""
    path = Path(path)
    if not path.is_file():
        raise FlightLogError(f"{path}: no such file")
    meta = _read_sidecar(path)
    table = _Table.read(path)
    t = table.column("t")
    steps = np.diff(t)
    if np.any(steps <= 0):
        first = int(np.flatnonzero(steps <= 0)[0])
        raise FlightLogError(
            f"{path}: column 't' is not strictly increasing: line {first + 3} has t={t[first + 1]!r} "
            f"after t={t[first]!r}"
        )
    log = FlightLog(
        t=t,
        position=table.columns(("px", "py", "pz")),
        quaternion=table.columns(("qw", "qx", "qy", "qz")),
        thrust=table.column("thrust"),
        velocity=table.group(VELOCITY_COLUMNS, "velocity"),
        body_rates=table.group(BODY_RATE_COLUMNS, "body-rate"),
        reference=table.group(REFERENCE_COLUMNS, "reference", partial=True),
        meta=meta,
        source=str(path),
    )
    _check_plausible(path, log)
    return log


@dataclass(frozen=True)
class _Table:
    """The numbers of a flight-log CSV (rows, columns) by column name, read and checked."""

    path: Path
    header: list[str]
    values: np.ndarray

    @staticmethod
    def read(path: Path) -> _Table:
        with path.open(newline="") as handle:
            reader = csv.reader(handle)
            try:
                header = [name.strip() for name in next(reader)]
            except StopIteration:
                raise FlightLogError(f"{path}: empty file, expected a header row") from None
            rows = list(reader)
        missing = [name for name in REQUIRED_COLUMNS if name not in header]
        if missing:
            raise FlightLogError(f"{path}: missing column(s) {', '.join(missing)} (header: {', '.join(header)})")
        duplicated = sorted({name for name in header if header.count(name) > 1})
        if duplicated:
            raise FlightLogError(f"{path}: duplicated column(s) {', '.join(duplicated)}")
        if len(rows) < 2:
            raise FlightLogError(f"{path}: {len(rows)} data row(s); a flight needs at least 2")
        values = np.empty((len(rows), len(header)))
        for row_number, row in enumerate(rows, start=2):
            if len(row) != len(header):
                raise FlightLogError(f"{path}: line {row_number} has {len(row)} values, the header has {len(header)}")
            for i, text in enumerate(row):
                try:
                    values[row_number - 2, i] = float(text)
                except ValueError:
                    raise FlightLogError(
                        f"{path}: line {row_number}, column {header[i]!r}: not a number: {text!r}"
                    ) from None
        return _Table(path, header, values)

    def column(self, name: str) -> np.ndarray:
        """The finite values of one column (T,)."""
        values = self.values[:, self.header.index(name)]
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise FlightLogError(
                f"{self.path}: column {name!r} has {bad.size} NaN/infinite value(s), first at line {bad[0] + 2}"
            )
        return values

    def columns(self, names: tuple[str, ...]) -> np.ndarray:
        """Several columns side by side (T, k)."""
        return np.stack([self.column(name) for name in names], axis=1)

    def group(self, names: tuple[str, ...], label: str, partial: bool = False) -> np.ndarray | None:
        """An optional group of columns (T, k): all of them (or, `partial`, those there with NaN for the
        others), or None when none is there."""
        present = [name for name in names if name in self.header]
        if not present:
            return None
        if partial:
            rows = len(self.column(present[0]))
            return np.stack(
                [self.column(name) if name in self.header else np.full(rows, np.nan) for name in names], axis=1
            )
        if len(present) != len(names):
            absent = [name for name in names if name not in self.header]
            raise FlightLogError(f"{self.path}: {label} columns are incomplete: missing {', '.join(absent)}")
        return self.columns(names)


def _read_sidecar(path: Path) -> dict[str, Any]:
    sidecar = sidecar_path(path)
    if not sidecar.is_file():
        raise FlightLogError(f'{path}: sidecar {sidecar.name} is missing; it must hold at least {{"mass": kg}}')
    try:
        meta = json.loads(sidecar.read_text())
    except json.JSONDecodeError as error:
        raise FlightLogError(f"{sidecar}: not valid JSON: {error}") from None
    if not isinstance(meta, dict):
        raise FlightLogError(f"{sidecar}: expected a JSON object")
    mass = meta.get("mass")
    if not isinstance(mass, int | float) or isinstance(mass, bool) or not math.isfinite(mass) or mass <= 0:
        raise FlightLogError(f"{sidecar}: 'mass' must be a positive number of kilograms, got {mass!r}")
    return meta


def _check_plausible(path: Path, log: FlightLog) -> None:
    """Catch likely unit mistakes rather than analysing nonsense."""
    norms = np.linalg.norm(log.quaternion, axis=1)
    worst = int(np.argmax(np.abs(norms - 1.0)))
    if abs(norms[worst] - 1.0) > _QUATERNION_NORM_TOLERANCE:
        raise FlightLogError(
            f"{path}: columns 'qw,qx,qy,qz' are not a unit quaternion (norm {norms[worst]:.4f} at line {worst + 2})"
        )
    extent = float(np.max(np.abs(log.position)))
    if extent > _MAX_PLAUSIBLE_POSITION_M:
        raise FlightLogError(
            f"{path}: columns 'px,py,pz' reach {extent:.0f}; positions must be metres (millimetres by mistake?)"
        )
    if np.any(log.thrust < 0):
        raise FlightLogError(f"{path}: column 'thrust' has negative values; it must be the collective thrust in N")
