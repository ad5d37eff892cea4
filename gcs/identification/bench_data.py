"""Thrust-stand CSV files (docs/vehicle-modelling.md): reading and the checks that catch unusable data.

One CSV per motor + propeller, header row, one row per sample, SI units:

- `speed_rad_s` [rad/s]: measured rotor speed (required);
- `thrust_n` [N]: thrust of the one rotor (required);
- `torque_n_m` [N m]: reaction torque about the rotor axis (required; its sign depends on the
  direction of rotation, so only its magnitude is used);
- `current_a` [A]: motor current (optional; gives the maximum speed at a current limit);
- `time_s` [s] with `command` (PWM [us], throttle or commanded speed; any unit, only its jumps
  matter): a time series with step tests (optional; gives the motor time constants).
- `pwm_us` may be present for the record; it is not used for fitting.

`read_bench_csv` raises `BenchDataError` naming the file and the column for anything that
cannot support a fit: missing columns, non-numbers, NaNs, too few points and units that look
wrong (RPM instead of rad/s, grams instead of newtons, N mm instead of N m).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SPEED = "speed_rad_s"
THRUST = "thrust_n"
TORQUE = "torque_n_m"
CURRENT = "current_a"
TIME = "time_s"
COMMAND = "command"
REQUIRED_COLUMNS = (SPEED, THRUST, TORQUE)
OPTIONAL_COLUMNS = (CURRENT, TIME, COMMAND, "pwm_us")

MIN_STATIC_POINTS = 8
"""Fewest samples for the static fits (k_t, k_m, current curve): 1-3 parameters plus an error estimate."""
MIN_SPEED_SPAN = 1.5
"""The sweep must cover max speed / min positive speed >= this, or T = k w^2 is barely tested."""
MIN_RANK_CORRELATION = 0.9
"""Spearman correlation of thrust with speed below this: thrust does not increase with speed."""
MAX_PLAUSIBLE_SPEED_RAD_S = 8000.0
"""~76,000 RPM; faster than any swarm-quadrotor motor, so larger values are most likely RPM."""
MAX_PLAUSIBLE_ROTOR_THRUST_N = 100.0
"""~10 kgf per rotor; larger values are most likely grams-force."""
MOMENT_CONSTANT_RANGE_M = (1e-3, 0.2)
"""Plausible k_m = Q / T [m] (Crazyflie 6e-3, NUSwarm 1.6e-2, Iris 6e-2, DESIGN §2)."""
_RPM_PER_RAD_S = 60.0 / (2.0 * np.pi)


class BenchDataError(ValueError):
    """Bench data that cannot support a fit; the message names the file, the column and the reason."""


@dataclass(frozen=True)
class BenchData:
    """One rotor's thrust-stand samples, arrays (S,).

    Attributes:
        speed_rad_s, thrust_n, torque_n_m: measured speed [rad/s], thrust [N], |torque| [N m].
        current_a: [A] or None.
        time_s: [s] or None (then there are no step tests).
        command: the commanded signal (any unit) or None.
        source: file name, for messages.
    """

    speed_rad_s: np.ndarray
    thrust_n: np.ndarray
    torque_n_m: np.ndarray
    current_a: np.ndarray | None = None
    time_s: np.ndarray | None = None
    command: np.ndarray | None = None
    source: str = "bench data"

    def __len__(self) -> int:
        return int(self.speed_rad_s.shape[0])


def read_bench_csv(path: str | Path) -> BenchData:
    """Read and check a thrust-stand CSV (columns in the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise BenchDataError(f"{path}: no such file")
    with path.open(newline="") as handle:
        reader = csv.reader(row for row in handle if not row.lstrip().startswith("#"))
        try:
            header = [name.strip() for name in next(reader)]
        except StopIteration:
            raise BenchDataError(f"{path}: empty file, expected a header row") from None
        rows = [row for row in reader if any(cell.strip() for cell in row)]
    _check_header(path, header)
    table: dict[str, list[float]] = {name: [] for name in header}
    for line, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise BenchDataError(f"{path}: line {line} has {len(row)} values, the header has {len(header)}")
        for name, text in zip(header, row, strict=True):
            try:
                table[name].append(float(text))
            except ValueError:
                raise BenchDataError(f"{path}: line {line}, column {name!r}: not a number: {text!r}") from None
    columns = {name: np.asarray(values) for name, values in table.items()}
    data = BenchData(
        speed_rad_s=columns[SPEED],
        thrust_n=columns[THRUST],
        torque_n_m=columns[TORQUE],
        current_a=columns.get(CURRENT),
        time_s=columns.get(TIME),
        command=columns.get(COMMAND),
        source=str(path),
    )
    return check_bench_data(data)


def _check_header(path: Path, header: list[str]) -> None:
    lowered = {name.lower() for name in header}
    if SPEED not in header and lowered & {"rpm", "speed_rpm", "motor_rpm"}:
        raise BenchDataError(
            f"{path}: column {SPEED!r} is missing and the file has RPM; convert: rad/s = RPM x 2 pi / 60"
        )
    if THRUST not in header and lowered & {"thrust_g", "thrust_gf", "thrust_kgf"}:
        raise BenchDataError(
            f"{path}: column {THRUST!r} is missing and thrust is in grams; convert: N = gf x 9.80665e-3"
        )
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise BenchDataError(
            f"{path}: missing column(s) {', '.join(missing)} (header: {', '.join(header)}); "
            "see docs/vehicle-modelling.md for the bench CSV format"
        )
    duplicated = sorted({name for name in header if header.count(name) > 1})
    if duplicated:
        raise BenchDataError(f"{path}: duplicated column(s) {', '.join(duplicated)}")
    if TIME in header and COMMAND not in header:
        raise BenchDataError(f"{path}: column {TIME!r} needs a {COMMAND!r} column to find the steps of a step test")


def check_bench_data(data: BenchData) -> BenchData:
    """Reject data that cannot support the fits; returns `data` with |torque| when it passes."""
    _check_finite(data)
    _check_speed(data)
    _check_thrust(data)
    torque = np.abs(data.torque_n_m)
    _check_torque(data, torque)
    _check_current_and_time(data)
    return BenchData(data.speed_rad_s, data.thrust_n, torque, data.current_a, data.time_s, data.command, data.source)


def _check_finite(data: BenchData) -> None:
    columns = {SPEED: data.speed_rad_s, THRUST: data.thrust_n, TORQUE: data.torque_n_m, CURRENT: data.current_a,
               TIME: data.time_s, COMMAND: data.command}
    for name, values in columns.items():
        if values is None:
            continue
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise BenchDataError(
                f"{data.source}: column {name!r} has {bad.size} NaN/infinite value(s), first at row {bad[0] + 1}"
            )


def _check_speed(data: BenchData) -> None:
    src, speed = data.source, data.speed_rad_s
    spinning = speed > 0
    if int(np.count_nonzero(spinning)) < MIN_STATIC_POINTS:
        raise BenchDataError(
            f"{src}: column {SPEED!r} has {int(np.count_nonzero(spinning))} sample(s) with the rotor spinning; "
            f"a fit needs at least {MIN_STATIC_POINTS}"
        )
    if float(np.min(speed)) < 0:
        raise BenchDataError(f"{src}: column {SPEED!r} has negative speeds; give the magnitude [rad/s]")
    top = float(np.max(speed))
    if top > MAX_PLAUSIBLE_SPEED_RAD_S:
        raise BenchDataError(
            f"{src}: column {SPEED!r} reaches {top:.0f}, above {MAX_PLAUSIBLE_SPEED_RAD_S:.0f} rad/s; this looks like "
            f"RPM ({top / _RPM_PER_RAD_S:.0f} rad/s if so): convert with rad/s = RPM x 2 pi / 60"
        )
    if top / float(np.min(speed[spinning])) < MIN_SPEED_SPAN:
        raise BenchDataError(
            f"{src}: column {SPEED!r} spans {float(np.min(speed[spinning])):.0f}..{top:.0f} rad/s; sweep at least a "
            f"factor {MIN_SPEED_SPAN} in speed"
        )


def _check_thrust(data: BenchData) -> None:
    src, speed, thrust = data.source, data.speed_rad_s, data.thrust_n
    if float(np.max(thrust)) > MAX_PLAUSIBLE_ROTOR_THRUST_N:
        raise BenchDataError(
            f"{src}: column {THRUST!r} reaches {float(np.max(thrust)):.0f}, above {MAX_PLAUSIBLE_ROTOR_THRUST_N:.0f} N "
            "for one rotor; this looks like grams-force: convert with N = gf x 9.80665e-3"
        )
    spinning = speed > 0
    correlation = spearman(speed[spinning], thrust[spinning])
    if not correlation >= MIN_RANK_CORRELATION:
        raise BenchDataError(
            f"{src}: column {THRUST!r} does not increase with {SPEED!r} (rank correlation {correlation:.2f} < "
            f"{MIN_RANK_CORRELATION}); check the columns, the load-cell sign and the tare"
        )


def _check_torque(data: BenchData, torque: np.ndarray) -> None:
    src, thrust = data.source, data.thrust_n
    loaded = thrust > 0.2 * float(np.max(thrust))
    ratio = float(np.median(torque[loaded] / thrust[loaded]))
    low, high = MOMENT_CONSTANT_RANGE_M
    if ratio > high:
        raise BenchDataError(
            f"{src}: column {TORQUE!r}: torque / thrust is {ratio:.3g} m, above {high} m; this looks like N mm "
            "(convert with N m = N mm / 1000)"
        )
    if ratio < low:
        raise BenchDataError(
            f"{src}: columns {TORQUE!r}/{THRUST!r}: torque / thrust is {ratio:.3g} m, below {low} m; thrust looks like "
            "grams-force (N = gf x 9.80665e-3) or torque is not in N m"
        )


def _check_current_and_time(data: BenchData) -> None:
    src = data.source
    if data.current_a is not None and float(np.min(data.current_a)) < 0:
        raise BenchDataError(f"{src}: column {CURRENT!r} has negative values; give the motor current [A]")
    if data.time_s is not None and np.any(np.diff(data.time_s) <= 0):
        first = int(np.flatnonzero(np.diff(data.time_s) <= 0)[0])
        raise BenchDataError(f"{src}: column {TIME!r} is not strictly increasing (row {first + 2})")


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation (Pearson correlation of the ranks; ties get arbitrary order)."""
    rx = np.argsort(np.argsort(x)).astype(float)
    ry = np.argsort(np.argsort(y)).astype(float)
    if np.std(rx) == 0 or np.std(ry) == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def write_bench_csv(path: str | Path, data: BenchData) -> Path:
    """Write `data` in the bench CSV format (for examples and tests)."""
    path = Path(path)
    columns = {SPEED: data.speed_rad_s, THRUST: data.thrust_n, TORQUE: data.torque_n_m, CURRENT: data.current_a,
               TIME: data.time_s, COMMAND: data.command}
    present = {name: values for name, values in columns.items() if values is not None}
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(present))
        writer.writerows(zip(*(map(repr, map(float, v)) for v in present.values()), strict=True))
    return path
