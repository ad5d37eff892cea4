"""PX4 ULog -> flight-log CSV (DESIGN §8), handling field names of several PX4 versions.

PX4 logs are NED/FRD with microsecond timestamps; array fields are flattened (`q[0]`).
The time base is `vehicle_local_position`; the other topics are brought onto it: the
attitude by normalised linear interpolation of the quaternion, body rates linearly, and the
commands (thrust, setpoints) by sample-and-hold, since that is what the vehicle flew with.

PX4 logs a normalised collective thrust (0..1). Newtons come from ONE constant hover thrust per
flight: thrust_N = thrust_normalised / hover_thrust * m g. PX4 linearises the motor curve
(THR_MDL_FAC) in its allocator, so its collective setpoint is proportional to the thrust it
means. The hover thrust is, in order:
- `hover_thrust` given by the user (a bench test, another flight): independent of this flight,
  so a thrust scale stays observable against it;
- the **steady hover of this flight**: the median of thrust x cos(tilt) x g / (g + a_z) over the
  samples where the vehicle hovers (mean speed below STEADY_SPEED_M_S, mean acceleration below
  STEADY_ACCELERATION_M_S2, a thrust that carries the vehicle and does not ramp, not landed by
  PX4's land detector) for at least MIN_HOVER_S. Thrust then equals the weight in hover by
  construction, so a thrust-scale or mass error is absorbed: the sidecar says so
  (`thrust_calibration.absorbs`) and the gap tool reports thrust_scale as unobservable, not absent;
- the MPC_THR_HOVER parameter (a setting, independent of the data), when the flight never hovers.
Never PX4's `hover_thrust_estimate`: it adapts during the flight to exactly the thrust-scale and
battery-sag effects the gap tool looks for (its range is recorded for information only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.flightlog import REFERENCE_COLUMNS, FlightLog, FlightLogError, UnanalysableFlightError
from gcs.frames import frd_to_flu, ned_to_enu, quat_ned_frd_to_enu_flu, yaw_ned_to_enu
from gcs.types import GRAVITY_M_S2

_MICROSECONDS = 1e-6
STEADY_SPEED_M_S = 0.5
"""Steady hover: speed below this [m/s] ..."""
STEADY_ACCELERATION_M_S2 = 0.5
"""... and acceleration below this [m/s^2] ..."""
MIN_HOVER_S = 2.0
"""... for at least this long in total [s], else the calibration falls back to MPC_THR_HOVER."""
STEADY_THRUST_CHANGE = 0.1
"""... with a thrust that changes by less than this fraction across the window (not spooling up on the ground) ..."""
STEADY_WINDOW_S = 2.0
"""Speed and acceleration of steady hover are means over this window [s] (EKF outputs are noisy per sample)."""


class UlogImportError(FlightLogError):
    """A ULog that cannot be converted; the message names the file and the topic or field."""


@dataclass(frozen=True)
class UlogImport:
    """A converted ULog: the flight log and what the conversion decided, for the user."""

    log: FlightLog
    notes: list[str] = field(default_factory=list)


def import_ulog(
    path: str | Path, *, mass_kg: float, hover_thrust: float | None = None, airborne_only: bool = False
) -> UlogImport:
    """Convert a PX4 ULog file to a `FlightLog` in ENU/FLU with thrust in newtons.

    Args:
        path: the .ulg file.
        mass_kg: vehicle mass [kg] (ULogs do not carry it).
        hover_thrust: normalised hover thrust (0..1) to calibrate with instead of this flight's steady hover.
        airborne_only: keep only the longest span PX4's land detector calls airborne (what the
            gap tool can analyse: on the ground the ground, not the thrust, holds the vehicle up).
    """
    path = Path(path)
    if not mass_kg > 0:
        raise UlogImportError(f"{path}: mass must be a positive number of kilograms, got {mass_kg!r}")
    ulog = _read(path)
    topics = {(d.name, d.multi_id): d.data for d in ulog.data_list}
    notes: list[str] = []

    def topic(name: str) -> dict[str, np.ndarray] | None:
        return topics.get((name, 0))

    local = _require(path, topic("vehicle_local_position"), "vehicle_local_position")
    attitude = _require(path, topic("vehicle_attitude"), "vehicle_attitude")
    t_us = local["timestamp"].astype(np.int64)
    keep = np.concatenate([[True], np.diff(t_us) > 0])
    if not np.all(keep):
        notes.append(f"vehicle_local_position: {int(np.sum(~keep))} sample(s) with a repeated timestamp skipped")
    thrust_time, thrust_normalised, thrust_source = _thrust(path, topic)
    notes.append(f"thrust from {thrust_source}")
    keep &= _overlap(path, topic, t_us, attitude, thrust_time, airborne_only, notes)
    t_us = t_us[keep]
    if t_us.size < 2:
        raise UlogImportError(f"{path}: vehicle_local_position, vehicle_attitude and the thrust never overlap in time")
    position = ned_to_enu(_fields(local, ("x", "y", "z"))[keep])
    velocity = ned_to_enu(_fields(local, ("vx", "vy", "vz"))[keep])
    quaternion = quat_ned_frd_to_enu_flu(_interpolate_quaternion(attitude, t_us))
    body_rates = _body_rates(topic, attitude, t_us, notes)

    normalised = _hold(thrust_time, thrust_normalised, t_us)
    calibration = _calibration(ulog, topic, t_us, normalised, quaternion, velocity, position, hover_thrust)
    notes.append(f"thrust calibration: {calibration['description']}")
    meta: dict[str, Any] = {
        "mass": mass_kg,
        "source": str(path),
        "converter": "gcs import-ulog",
        "px4_version": str(ulog.msg_info_dict.get("ver_sw_release", "unknown")),
        "hardware": str(ulog.msg_info_dict.get("ver_hw", "unknown")),
        "thrust_source": thrust_source,
        "hover_thrust_source": calibration["method"],
        "thrust_calibration": calibration,
        "height_above_ground": False,  # z = 0 is the EKF origin, not the floor
        "t0_us": int(t_us[0]),
    }
    log = FlightLog(
        t=(t_us - t_us[0]) * _MICROSECONDS,
        position=position,
        quaternion=quaternion,
        thrust=normalised / calibration["hover_thrust"] * mass_kg * GRAVITY_M_S2,
        velocity=velocity,
        body_rates=body_rates,
        reference=_reference(topic, t_us, notes),
        meta=meta,
        source=str(path),
    )
    return UlogImport(log=log, notes=notes)


def _read(path: Path) -> Any:
    """The parsed ULog (UlogImportError for a file pyulog cannot read)."""
    from pyulog import ULog

    try:
        return ULog(str(path))
    except Exception as error:  # pyulog raises bare exceptions for corrupt files
        raise UlogImportError(f"{path}: not a readable ULog: {error}") from None


def _overlap(
    path: Path,
    topic: Any,
    t_us: np.ndarray,
    attitude: dict[str, np.ndarray],
    thrust_time: np.ndarray,
    airborne_only: bool,
    notes: list[str],
) -> np.ndarray:
    """Mask (T,) of the local-position samples at `t_us` [us] inside the span of the attitude and thrust topics
    (and, `airborne_only`, PX4's longest airborne span); what is dropped is noted."""
    keep = np.ones(t_us.shape, dtype=bool)
    window = (
        max(t_us[0], attitude["timestamp"][0], thrust_time[0]),
        min(t_us[-1], attitude["timestamp"][-1]),
    )
    keep &= (t_us >= window[0]) & (t_us <= window[1])
    dropped = int(np.sum((t_us < window[0]) | (t_us > window[1])))
    if dropped:
        notes.append(f"{dropped} position sample(s) outside the span of attitude and thrust topics not written")
    if airborne_only:
        keep &= _airborne_span(path, topic, t_us, notes)
    return keep


def _airborne_span(path: Path, topic: Any, t_us: np.ndarray, notes: list[str]) -> np.ndarray:
    """Mask (T,) of the longest contiguous run of samples with vehicle_land_detected.landed == 0."""
    detected = topic("vehicle_land_detected")
    if detected is None or "landed" not in detected:
        raise UnanalysableFlightError(
            f"{path}: no vehicle_land_detected topic, so the airborne part cannot be found"
        )
    airborne = _hold(detected["timestamp"].astype(np.int64), np.asarray(detected["landed"]) == 0, t_us)
    if not np.any(airborne):
        raise UnanalysableFlightError(
            f"{path}: the vehicle never left the ground (vehicle_land_detected.landed is always 1)"
        )
    edges = np.flatnonzero(np.diff(np.concatenate([[0], airborne.astype(int), [0]])))
    starts, ends = edges[::2], edges[1::2]
    longest = int(np.argmax(ends - starts))
    mask = np.zeros(t_us.shape, dtype=bool)
    mask[starts[longest] : ends[longest]] = True
    notes.append(
        f"airborne only: kept {(t_us[ends[longest] - 1] - t_us[starts[longest]]) * _MICROSECONDS:.1f} s "
        f"({len(starts)} airborne span(s) in the log, {int(np.sum(~mask))} sample(s) on the ground or in "
        "shorter spans left out)"
    )
    return mask


def _require(path: Path, data: dict[str, np.ndarray] | None, name: str) -> dict[str, np.ndarray]:
    if data is None:
        raise UlogImportError(f"{path}: topic {name!r} is not logged; it is needed for a flight log")
    return data


def _fields(data: dict[str, np.ndarray], names: tuple[str, ...]) -> np.ndarray:
    return np.stack([np.asarray(data[name], dtype=float) for name in names], axis=-1)


def _first_present(data: dict[str, np.ndarray], *candidates: tuple[str, ...]) -> tuple[str, ...] | None:
    for names in candidates:
        if all(name in data for name in names):
            return names
    return None


def _thrust(path: Path, topic: Any) -> tuple[np.ndarray, np.ndarray, str]:
    """Normalised collective thrust command (0..1, up positive) and its timestamps [us]."""
    sources = [
        ("vehicle_thrust_setpoint", "xyz[2]", -1.0),  # PX4 >= 1.14, body z down: thrust is -z
        ("vehicle_attitude_setpoint", "thrust_body[2]", -1.0),  # PX4 1.10 - 1.13
        ("vehicle_attitude_setpoint", "thrust", 1.0),  # PX4 <= 1.9
        ("actuator_controls_0", "control[3]", 1.0),  # mixer input, oldest logs
    ]
    for name, column, sign in sources:
        data = topic(name)
        if data is not None and column in data and len(data[column]) >= 2:
            values = sign * np.asarray(data[column], dtype=float)
            finite = np.isfinite(values)
            return data["timestamp"][finite].astype(np.int64), values[finite], f"{name}.{column}"
    raise UlogImportError(
        f"{path}: no thrust command topic: looked for vehicle_thrust_setpoint.xyz[2], "
        "vehicle_attitude_setpoint.thrust_body[2] or .thrust, actuator_controls_0.control[3]"
    )


def _calibration(
    ulog: Any, topic: Any, t_us: np.ndarray, normalised: np.ndarray, quaternion_enu: np.ndarray,
    velocity_enu: np.ndarray, position_enu: np.ndarray, override: float | None,
) -> dict[str, Any]:
    """The one constant hover thrust of the flight and where it comes from (module doc), as the sidecar records it."""
    parameters = ulog.initial_parameters
    info: dict[str, Any] = {"thr_mdl_fac": parameters.get("THR_MDL_FAC"),
                            "mpc_thr_hover": parameters.get("MPC_THR_HOVER")}
    estimate = topic("hover_thrust_estimate")
    if estimate is not None and len(estimate["hover_thrust"]):
        values = np.asarray(estimate["hover_thrust"], dtype=float)
        values = values[np.isfinite(values) & (values > 0)]
        if values.size:
            info["px4_hover_thrust_estimate_range"] = [float(values.min()), float(values.max())]
    if override is not None:
        if not 0.0 < override < 1.0:
            raise UlogImportError(f"hover thrust must be between 0 and 1 (normalised), got {override!r}")
        return {**info, "method": "given", "hover_thrust": float(override), "absorbs": [],
                "description": f"hover thrust {override:.3f} given (--hover-thrust)"}
    hover = _steady_hover(topic, t_us, normalised, quaternion_enu, velocity_enu, position_enu)
    if hover is not None:
        value, seconds = hover
        return {**info, "method": "steady_hover", "hover_thrust": value, "hover_seconds": seconds,
                "absorbs": ["thrust_scale"],
                "description": f"hover thrust {value:.3f}, the median over {seconds:.1f} s of steady hover in this "
                "flight (a thrust-scale or mass error is absorbed by it)"}
    parameter = parameters.get("MPC_THR_HOVER")
    if parameter is not None and 0 < parameter < 1:
        return {**info, "method": "parameter MPC_THR_HOVER", "hover_thrust": float(parameter), "absorbs": [],
                "description": f"hover thrust {parameter:.3f} from the MPC_THR_HOVER parameter (the flight has "
                f"less than {MIN_HOVER_S:g} s of steady hover)"}
    raise UlogImportError(
        f"the flight has less than {MIN_HOVER_S:g} s of steady hover and no MPC_THR_HOVER parameter: "
        "give --hover-thrust"
    )


def _steady_hover(
    topic: Any, t_us: np.ndarray, normalised: np.ndarray, quaternion_enu: np.ndarray, velocity_enu: np.ndarray,
    position_enu: np.ndarray,
) -> tuple[float, float] | None:
    """(median hover thrust, seconds) over the steady-hover samples (module doc), or None when too few.

    EKF velocity and acceleration are noisy sample by sample (SIH: 0.3 m/s, 1 m/s^2 in hover), so
    "steady" is judged on the mean velocity and the mean acceleration over `STEADY_WINDOW_S`
    centred on each sample: the displacement and the velocity change across the window.
    """
    t = t_us * _MICROSECONDS
    half = 0.5 * STEADY_WINDOW_S
    before, after = np.clip(t - half, t[0], t[-1]), np.clip(t + half, t[0], t[-1])
    span = np.maximum(after - before, 1e-9)

    def across(values: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(after, t, values[:, i]) - np.interp(before, t, values[:, i]) for i in range(3)],
                        axis=1) / span[:, None]

    mean_velocity, mean_acceleration = across(position_enu), across(velocity_enu)
    thrust_change = np.abs(np.interp(after, t, normalised) - np.interp(before, t, normalised))
    x, y = quaternion_enu[:, 1], quaternion_enu[:, 2]
    cos_tilt = 1.0 - 2.0 * (x**2 + y**2)  # R[2, 2] of the body->world rotation
    steady = (
        (span >= 0.99 * STEADY_WINDOW_S)
        & (np.linalg.norm(mean_velocity, axis=1) < STEADY_SPEED_M_S)
        & (np.linalg.norm(mean_acceleration, axis=1) < STEADY_ACCELERATION_M_S2)
        & (cos_tilt > 0.5)
        & (thrust_change < STEADY_THRUST_CHANGE * np.maximum(normalised, 1e-6))
    )
    detected = topic("vehicle_land_detected")
    if detected is not None:
        for flag in ("landed", "maybe_landed", "ground_contact"):
            if flag in detected:
                steady &= _hold(detected["timestamp"].astype(np.int64), np.asarray(detected[flag]) == 0, t_us)
    # On the ground the thrust ramps between idle and hover while nothing moves: keep the thrust that carries.
    if steady.any():
        steady &= normalised > 0.5 * np.median(normalised[steady])
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    seconds = float(steady.sum() * dt)
    if seconds < MIN_HOVER_S:
        return None
    vertical = GRAVITY_M_S2 + mean_acceleration[steady, 2]
    hover = normalised[steady] * cos_tilt[steady] * GRAVITY_M_S2 / vertical
    return float(np.median(hover)), seconds


def _hold(source_t: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Sample-and-hold of `values` (K, ...) at times `t`; before the first sample, the first value."""
    index = np.clip(np.searchsorted(source_t, t, side="right") - 1, 0, len(source_t) - 1)
    return values[index]


def _interpolate_quaternion(attitude: dict[str, np.ndarray], t_us: np.ndarray) -> np.ndarray:
    q = _fields(attitude, ("q[0]", "q[1]", "q[2]", "q[3]"))
    # Make consecutive samples lie in one hemisphere so interpolation takes the short way.
    flips = np.cumsum(np.concatenate([[0], np.sum(q[1:] * q[:-1], axis=1) < 0])) % 2
    q = np.where(flips[:, None] == 1, -q, q)
    source_t = attitude["timestamp"].astype(float)
    out = np.stack([np.interp(t_us, source_t, q[:, i]) for i in range(4)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _body_rates(topic: Any, attitude: dict[str, np.ndarray], t_us: np.ndarray, notes: list[str]) -> np.ndarray | None:
    rates = topic("vehicle_angular_velocity")
    if rates is not None and "xyz[0]" in rates:
        names: tuple[str, ...] = ("xyz[0]", "xyz[1]", "xyz[2]")
        source = rates
    elif "rollspeed" in attitude:
        names, source = ("rollspeed", "pitchspeed", "yawspeed"), attitude
    else:
        notes.append("no body rates logged: wx, wy, wz not written")
        return None
    values = _fields(source, names)
    source_t = source["timestamp"].astype(float)
    frd = np.stack([np.interp(t_us, source_t, values[:, i]) for i in range(3)], axis=1)
    return frd_to_flu(frd)


def _reference(topic: Any, t_us: np.ndarray, notes: list[str]) -> np.ndarray | None:
    """sp_px..sp_yaw (T, 10) in ENU, NaN for the columns not defined throughout; None (with a note) when none is."""
    newer = topic("trajectory_setpoint")
    older = topic("vehicle_local_position_setpoint")
    if newer is not None and "position[0]" in newer:
        data, name = newer, "trajectory_setpoint"
        columns: tuple[str, ...] = tuple(
            f"{kind}[{i}]" for kind in ("position", "velocity", "acceleration") for i in range(3)
        )
    elif older is not None and _first_present(older, ("x", "vx", "acc_x")) is not None:
        data, name = older, "vehicle_local_position_setpoint"
        columns = ("x", "y", "z", "vx", "vy", "vz", "acc_x", "acc_y", "acc_z")
    elif older is not None and "x" in older:
        data, name = older, "vehicle_local_position_setpoint"
        columns = ("x", "y", "z", "vx", "vy", "vz", "acceleration[0]", "acceleration[1]", "acceleration[2]")
    else:
        notes.append("no position setpoint topic logged: reference columns not written")
        return None
    if not all(column in data for column in (*columns, "yaw")):
        notes.append(f"{name}: fields differ from the known PX4 layouts; reference columns not written")
        return None
    held = _hold(data["timestamp"].astype(np.int64), _fields(data, (*columns, "yaw")), t_us)
    ned = held.copy()
    undefined = ~np.isfinite(ned)
    partial = [name for name, bad in zip(REFERENCE_COLUMNS, undefined.T, strict=True) if bad.any()]
    ned[:, undefined.any(axis=0)] = np.nan  # a column is written only where it is defined throughout
    if partial:
        notes.append(
            f"{name}: {', '.join(partial)}: an axis left uncontrolled (NaN) in part of the flight; "
            "those reference columns are not written (the others are)"
        )
    if np.all(np.isnan(ned)):
        return None
    return np.concatenate(
        [ned_to_enu(ned[:, 0:3]), ned_to_enu(ned[:, 3:6]), ned_to_enu(ned[:, 6:9]), yaw_ned_to_enu(ned[:, 9])[:, None]],
        axis=1,
    )
