"""Principal moments of inertia from bifilar-pendulum periods (pure, plus a small CSV reader).

The vehicle hangs level from two parallel vertical wires of length L, a distance D apart and
symmetric about the axis being measured, which is vertical. For small twists theta each wire
tilts by (D/2) theta / L, so the restoring torque is m g (D/2)^2 theta / L and the period is
T = 2 pi sqrt(I L / (m g (D/2)^2)), i.e.

    I = m g D^2 T^2 / (16 pi^2 L)

(M. R. Jardin and E. R. Mueller, "Optimized measurements of unmanned-air-vehicle mass moment
of inertia with a bifilar pendulum", J. Aircraft 46(3), 2009, eq. 1; wire mass, air drag and
large angles neglected). Hang the vehicle three times, with x, y and z vertical in turn.

CSV columns (one row per timed measurement; several rows per axis are averaged):
`axis` (x, y or z, the FLU body axis that is vertical), `period_s` [s] (one oscillation; time
10-20 oscillations and divide), `wire_length_m` [m], `wire_separation_m` [m], `mass_kg` [kg]
(the suspended mass: the vehicle, plus any fixture, which is subtracted by `fixture_kg_m2`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.identification.bench_data import BenchDataError
from gcs.types import GRAVITY_M_S2

PENDULUM_COLUMNS = ("axis", "period_s", "wire_length_m", "wire_separation_m", "mass_kg")
AXES = ("x", "y", "z")


def bifilar_inertia(mass_kg: float, period_s: float, wire_length_m: float, wire_separation_m: float) -> float:
    """I = m g D^2 T^2 / (16 pi^2 L) [kg m^2] (Jardin & Mueller 2009, eq. 1)."""
    return mass_kg * GRAVITY_M_S2 * wire_separation_m**2 * period_s**2 / (16.0 * math.pi**2 * wire_length_m)


def bifilar_period(mass_kg: float, inertia_kg_m2: float, wire_length_m: float, wire_separation_m: float) -> float:
    """The period [s] of the pendulum for a given inertia (the inverse of `bifilar_inertia`)."""
    return 4.0 * math.pi * math.sqrt(inertia_kg_m2 * wire_length_m / (mass_kg * GRAVITY_M_S2)) / wire_separation_m


@dataclass(frozen=True)
class InertiaEstimate:
    """Principal moments (Ixx, Iyy, Izz) [kg m^2] with the standard error of each mean (0 for one row)."""

    inertia_kg_m2: tuple[float, float, float]
    standard_error_kg_m2: tuple[float, float, float]
    counts: tuple[int, int, int]
    source: str


def read_pendulum_csv(path: str | Path) -> InertiaEstimate:
    """Read bifilar measurements (columns in the module docstring) and return the inertia."""
    path = Path(path)
    if not path.is_file():
        raise BenchDataError(f"{path}: no such file")
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(row for row in handle if not row.lstrip().startswith("#")))
    if not rows:
        raise BenchDataError(f"{path}: no measurements (expected a header and one row per timed swing)")
    missing = [c for c in PENDULUM_COLUMNS if c not in rows[0]]
    if missing:
        raise BenchDataError(f"{path}: missing column(s) {', '.join(missing)}; see docs/vehicle-modelling.md")
    per_axis: dict[str, list[float]] = {axis: [] for axis in AXES}
    for line, row in enumerate(rows, start=2):
        axis = (row["axis"] or "").strip().lower()
        if axis not in AXES:
            raise BenchDataError(f"{path}: line {line}, column 'axis': {row['axis']!r} is not x, y or z")
        values = {}
        for name in PENDULUM_COLUMNS[1:]:
            try:
                values[name] = float(row[name])
            except (TypeError, ValueError):
                raise BenchDataError(f"{path}: line {line}, column {name!r}: not a number: {row[name]!r}") from None
            if not (math.isfinite(values[name]) and values[name] > 0):
                raise BenchDataError(f"{path}: line {line}, column {name!r}: must be a positive number")
        per_axis[axis].append(bifilar_inertia(values["mass_kg"], values["period_s"], values["wire_length_m"],
                                              values["wire_separation_m"]))
    absent = [axis for axis in AXES if not per_axis[axis]]
    if absent:
        raise BenchDataError(f"{path}: column 'axis': no measurement about {', '.join(absent)}")
    x, y, z = (per_axis[a] for a in AXES)
    return InertiaEstimate(
        (_mean(x), _mean(y), _mean(z)), (_standard_error(x), _standard_error(y), _standard_error(z)),
        (len(x), len(y), len(z)), str(path),
    )


def _mean(values: list[float]) -> float:
    return float(np.mean(values))


def _standard_error(values: list[float]) -> float:
    """Standard error of the mean; 0 for a single measurement."""
    return float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1 else 0.0


def parse_inertia(text: str) -> tuple[float, float, float]:
    """'Ixx,Iyy,Izz' [kg m^2] (CAD values) as three positive floats."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise BenchDataError(f"--inertia {text!r}: expected three numbers Ixx,Iyy,Izz [kg m^2]") from None
    if len(values) != 3 or not all(math.isfinite(v) and v > 0 for v in values):
        raise BenchDataError(f"--inertia {text!r}: expected three positive numbers Ixx,Iyy,Izz [kg m^2]")
    return values[0], values[1], values[2]
