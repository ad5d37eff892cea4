"""Flight logs -> arrays the gap analysis works on (pure: takes FlightLog objects, no file I/O).

`prepare_flight` drops stale rows, puts the log on a uniform time grid, estimates velocity and
the matched-filtered acceleration from the positions, computes the nominal thrust the vehicle
actually produces for the logged command (its own motor lag when a vehicle config is given),
selects the flight samples from the data (`gcs.sim2real.segments`) and checks them for unit
mistakes that are certain (raising `FlightLogError` naming the file and column). Everything it
leaves out, and why, is in `FlightData.exclusions`; the attitude convention and the robust
weights come after, in `gcs.sim2real.checks`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs.flightlog import REFERENCE_COLUMNS, FlightLog, FlightLogError, UnanalysableFlightError
from gcs.geometry import quat_normalize, quat_to_rotation
from gcs.sim2real.segments import THRUST_RATIO_CERTAIN_ERROR, Exclusion, exclusion, select_airborne
from gcs.sim2real.signals import DerivativeFilter, correlate_at, correlate_valid, derivative_filter, position_noise_std
from gcs.sim_agents.drag import rotor_drag_acceleration, rotor_drag_coefficient_1_s
from gcs.types import GRAVITY_M_S2
from gcs.vehicle import ROTOR_COUNT, VehicleConfig

DEFAULT_WINDOW_S = 0.25
"""Savitzky-Golay window [s]: ~0.02 m/s^2 acceleration noise for 1 mm mocap noise at 100 Hz."""
DEFAULT_EVAL_RATE_HZ = 20.0
"""Rate [Hz] at which filtered signals are compared (the filter passes little above ~6 Hz)."""
_GRID_JITTER_TOLERANCE = 0.01
# A thrust more than THRUST_RATIO_CERTAIN_ERROR away from what the motion needs (m |a + g|) is a unit error, not
# physics: grams or kilogram-force for newtons, a normalised 0..1 thrust of a vehicle heavier than ~0.3 kg. No
# propeller model is off by 3x, and a payload that triples the mass leaves no thrust margin to fly with.
THRUST_RATIO_NOTEWORTHY = (0.8, 1.25)
"""Outside this band the thrust/need ratio is reported as a warning (a thrust or mass mismatch to expect)."""
_MAX_PLAUSIBLE_ACCELERATION_M_S2 = 60.0
_MIN_CHECKED_SPEED_M_S = 0.3
_MAX_VELOCITY_MISMATCH = 1.0
MAX_SAMPLE_PERIOD_S = 0.5
"""A median sample period this long is a time unit error (milliseconds or microseconds for seconds): no
flight log is that sparse, and the accelerations would be 10^6 too small to see anything."""


@dataclass(frozen=True)
class NominalModel:
    """What the simulator already models, beyond a = R e3 T/m - g e3.

    Attributes:
        motor_constant: k_t [N s^2/rad^2] (0: no motor model, thrust = command).
        time_constant_up_s, time_constant_down_s: rotor-speed lag [s].
        rotor_drag_coefficient: k_drag per rotor [N s^2/(m rad)] (0: none).
        max_rotor_speed: [rad/s] (commands saturate).
    """

    motor_constant: float = 0.0
    time_constant_up_s: float = 0.0
    time_constant_down_s: float = 0.0
    rotor_drag_coefficient: float = 0.0
    max_rotor_speed: float = math.inf
    zero_thrust_airspeed_m_s: float = math.inf
    """alpha of the plugin's axial-inflow thrust loss, thrust x (1 - |v_z body| / alpha) (inf: none)."""

    @staticmethod
    def from_vehicle(vehicle: VehicleConfig | None) -> NominalModel:
        if vehicle is None:
            return NominalModel()
        rotor = vehicle.rotor
        return NominalModel(
            motor_constant=rotor.motor_constant,
            time_constant_up_s=rotor.time_constant_up_s,
            time_constant_down_s=rotor.time_constant_down_s,
            rotor_drag_coefficient=rotor.rotor_drag_coefficient,
            max_rotor_speed=rotor.max_rot_velocity_rad_s,
            zero_thrust_airspeed_m_s=rotor.zero_thrust_airspeed_m_s,
        )


@dataclass(frozen=True)
class FlightData:
    """One agent's flight on a uniform grid. Shapes: T samples, M evaluation points, K neighbours.

    Attributes:
        name: source file (for messages).
        t: time from the start of the log [s], (T,).
        dt: sample period [s].
        position: measured [m; ENU], (T, 3).
        velocity: estimated [m/s; ENU], (T, 3).
        rotation: measured attitude body->world, (T, 3, 3).
        thrust: nominal applied thrust [N] (command through the nominal motor model, as a
            smooth sampled signal), (T,).
        thrust_command: logged command [N], (T,).
        nominal_drag_1_s: nominal linear rotor drag coefficient per sample [1/s], (T,).
        inflow_factor: nominal axial-inflow thrust factor 1 - |v_z body| / alpha, (T,).
        mass: [kg].
        height: above the ground plane [m], (T,).
        neighbours: other agents' positions [m; ENU] on this grid, (K, T, 3).
        index: evaluation sample indices (M,), decimated, inside the filter window, flight only.
        measured: matched-filtered measured acceleration at `index` [m/s^2], (M, 3).
        filter: the derivative filter used.
        noise_position_m: estimated mocap noise std [m].
        noise_acceleration_m_s2: its std after the SG second derivative [m/s^2] per axis.
        quaternion: the logged attitude as read, wxyz (T, 4) (the convention check compares readings).
        excluded: samples that are not flight (ground contact, transients, stale rows) (T,) bool.
        exclusions: what was left out and why (`gcs.sim2real.segments.Exclusion`).
        weight: robust weight of each evaluation point in every fit and score (M,) (1 until
            `gcs.sim2real.checks` sets the Huber weights).
        warnings: plausibility findings that did not stop the analysis.
        meta: the log's sidecar (thrust calibration, converter, ...).
        checks: what `gcs.sim2real.checks` found (attitude readings compared, robust weights).
        reference_columns: the sp_* columns the log has (the closed-loop gap uses them).
    """

    name: str
    t: np.ndarray
    dt: float
    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    thrust: np.ndarray
    thrust_command: np.ndarray
    nominal_drag_1_s: np.ndarray
    inflow_factor: np.ndarray
    mass: float
    height: np.ndarray
    neighbours: np.ndarray
    index: np.ndarray
    measured: np.ndarray
    filter: DerivativeFilter
    noise_position_m: float
    noise_acceleration_m_s2: float
    quaternion: np.ndarray
    excluded: np.ndarray
    exclusions: tuple[Exclusion, ...]
    weight: np.ndarray
    warnings: tuple[str, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)
    checks: dict[str, Any] = field(default_factory=dict)
    reference_columns: tuple[str, ...] = ()

    def filtered(self, signal: np.ndarray) -> np.ndarray:
        """A model acceleration signal (T, ...) through the matched kernel, at `index` -> (M, ...)."""
        return correlate_at(signal, self.filter.matched_second, self.index)


def prepare_flight(
    log: FlightLog,
    *,
    neighbours: Sequence[FlightLog] = (),
    nominal: NominalModel | None = None,
    window_s: float = DEFAULT_WINDOW_S,
    eval_rate_hz: float = DEFAULT_EVAL_RATE_HZ,
    ground_z_m: float = 0.0,
) -> FlightData:
    """Resample a log to a uniform grid, estimate its accelerations and select its flight samples (module doc).

    Raises:
        FlightLogError: a certain unit mistake (millimetres, a thrust 3x off what the motion needs).
        UnanalysableFlightError: a well-formed log without enough flight to analyse.
    """
    nominal = nominal or NominalModel()
    name = log.source or "<flight log>"
    t, position, quaternion, thrust_command, velocity_logged, holes = _uniform(log)
    dt = float(t[1] - t[0])
    filt = _derivative_filter(name, t, dt, window_s)
    rotation = quat_to_rotation(quat_normalize(quaternion))
    velocity, acceleration_all = _kinematics(name, position, velocity_logged, filt)
    height = position[:, 2] - ground_z_m
    thrust = nominal_thrust(thrust_command, dt, nominal)
    hover_speed = np.sqrt(np.maximum(thrust, 0.0) / (ROTOR_COUNT * nominal.motor_constant)) if (
        nominal.motor_constant > 0
    ) else np.zeros_like(thrust)
    drag = rotor_drag_coefficient_1_s(nominal.rotor_drag_coefficient, hover_speed, log.mass)
    _check_positions(name, acceleration_all, filt.half)
    samples = _flight_samples(log, name, t, dt, thrust, acceleration_all, height, holes, filt, eval_rate_hz)
    axial_speed = np.abs(np.einsum("ti,ti->t", rotation[:, :, 2], velocity))
    inflow = np.clip(1.0 - axial_speed / nominal.zero_thrust_airspeed_m_s, 0.0, 1.0)
    return FlightData(
        name=name,
        t=t,
        dt=dt,
        position=position,
        velocity=velocity,
        rotation=rotation,
        thrust=thrust,
        thrust_command=thrust_command,
        nominal_drag_1_s=drag,
        inflow_factor=inflow,
        mass=log.mass,
        height=height,
        neighbours=_neighbour_positions(log, t, neighbours),
        index=samples.index,
        measured=acceleration_all[samples.index],
        filter=filt,
        noise_position_m=position_noise_std(position),
        noise_acceleration_m_s2=position_noise_std(position) * float(np.linalg.norm(filt.second)),
        quaternion=quaternion,
        excluded=samples.excluded,
        exclusions=samples.exclusions,
        weight=np.ones(samples.index.shape[0]),
        warnings=samples.warnings,
        meta=dict(log.meta),
        reference_columns=reference_columns(log),
    )


def _derivative_filter(name: str, t: np.ndarray, dt: float, window_s: float) -> DerivativeFilter:
    """The derivative filter of a flight sampled every `dt` [s] (FlightLogError for ms time or too few samples)."""
    if dt >= MAX_SAMPLE_PERIOD_S:
        raise FlightLogError(
            f"{name}: column 't' has a median step of {dt:g}; it must be seconds (milliseconds or microseconds "
            "by mistake?)"
        )
    filt = derivative_filter(window_s, dt)
    if t.shape[0] < filt.window + 2:
        raise FlightLogError(f"{name}: {t.shape[0]} samples; the analysis needs at least {filt.window + 2}")
    return filt


def _kinematics(
    name: str, position: np.ndarray, velocity_logged: np.ndarray | None, filt: DerivativeFilter
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity [m/s] (the logged one when it is the rate of the positions) and acceleration [m/s^2], (T, 3) each."""
    velocity = correlate_valid(position, filt.first)
    if velocity_logged is not None:
        logged = correlate_valid(velocity_logged, filt.smooth)
        _check_velocity(name, logged, velocity)
        velocity = logged
    return _fill_edges(velocity, filt.half), correlate_valid(position, filt.second)


@dataclass(frozen=True)
class _FlightSamples:
    """The samples of a flight that are analysed, and what was left out and why."""

    index: np.ndarray
    excluded: np.ndarray
    exclusions: tuple[Exclusion, ...]
    warnings: tuple[str, ...]


def _flight_samples(
    log: FlightLog,
    name: str,
    t: np.ndarray,
    dt: float,
    thrust: np.ndarray,
    acceleration_all: np.ndarray,
    height: np.ndarray,
    holes: _Holes,
    filt: DerivativeFilter,
    eval_rate_hz: float,
) -> _FlightSamples:
    """Airborne samples chosen from the data (`select_airborne`), every `eval_rate_hz`, away from exclusions."""
    specific_force = np.linalg.norm(acceleration_all + np.array([0.0, 0.0, GRAVITY_M_S2]), axis=1)
    thrust_acceleration = correlate_valid((thrust / log.mass)[:, None], filt.matched_second)[:, 0]
    floor_known = log.meta.get("height_above_ground", True) is not False
    segmentation = select_airborne(t, dt, thrust_acceleration, specific_force, height if floor_known else None)
    excluded = segmentation.excluded | holes.mask
    flying = ~excluded & np.isfinite(specific_force)
    warnings = _check_thrust(name, thrust_acceleration[flying], specific_force[flying],
                             converter=log.meta.get("converter"), mass=log.mass)
    exclusions = (*holes.exclusions, *segmentation.exclusions)
    step = max(round(1.0 / (eval_rate_hz * dt)), 1)
    candidates = np.arange(filt.window, t.shape[0] - filt.window, step)
    near_ground = correlate_valid(excluded.astype(float)[:, None], np.ones(filt.window))[:, 0] > 0
    index = candidates[~near_ground[candidates]]
    if index.size < 10:
        left_out = "; ".join(f"{e.rule} {e.seconds:.1f} s" for e in exclusions) or "nothing left out"
        raise UnanalysableFlightError(
            f"{name}: column 'pz': fewer than 10 airborne samples of {t[-1]:.1f} s (is the vehicle flying? {left_out})"
        )
    return _FlightSamples(index, excluded, exclusions, tuple(warnings))


def _neighbour_positions(log: FlightLog, t: np.ndarray, neighbours: Sequence[FlightLog]) -> np.ndarray:
    """The other agents' positions [m] on this flight's grid, (K, T, 3)."""
    if not neighbours:
        return np.zeros((0, t.shape[0], 3))
    return np.stack(
        [np.stack([np.interp(t, o.t - log.t[0], o.position[:, i]) for i in range(3)], 1) for o in neighbours]
    )


def reference_columns(log: FlightLog) -> tuple[str, ...]:
    """The sp_* columns a log carries (absent ones are NaN in `FlightLog.reference`)."""
    if log.reference is None:
        return ()
    return tuple(name for i, name in enumerate(REFERENCE_COLUMNS) if np.all(np.isfinite(log.reference[:, i])))


def nominal_thrust(command: np.ndarray, dt: float, nominal: NominalModel) -> np.ndarray:
    """Applied collective thrust [N] at the sample instants for a command (T,) held over each sample.

    Without a motor model the zero-order-held command, seen as a smooth signal, sits half a
    sample late: its sampled equivalent is the mean of consecutive commands. With one, the
    rotor speed follows the commanded speed with the spin-up/spin-down lag (exact for a held
    command). That recursion is sequential; it runs once per flight, outside any search loop.
    """
    if nominal.motor_constant <= 0 or nominal.time_constant_up_s <= 0:
        held = np.empty_like(command)
        held[0] = command[0]
        held[1:] = 0.5 * (command[1:] + command[:-1])
        return held
    per_rotor = ROTOR_COUNT * nominal.motor_constant
    speed_command = np.minimum(np.sqrt(np.maximum(command, 0.0) / per_rotor), nominal.max_rotor_speed)
    decay_up = math.exp(-dt / nominal.time_constant_up_s)
    decay_down = math.exp(-dt / nominal.time_constant_down_s)
    speeds = np.empty_like(speed_command)
    speed = float(speed_command[0])
    for k, target in enumerate(speed_command.tolist()):
        speeds[k] = speed
        speed = target + (speed - target) * (decay_up if target > speed else decay_down)
    return per_rotor * speeds**2


def nominal_drag_acceleration(rotation: np.ndarray, velocity: np.ndarray, drag_1_s: np.ndarray) -> np.ndarray:
    """The nominal model's rotor drag [m/s^2; ENU], (T, 3): -d R P R^T v with P the rotor-plane projection.

    Args:
        rotation: attitude body->world (T, 3, 3).
        velocity: [m/s; ENU] (T, 3).
        drag_1_s: linear drag coefficient per sample [1/s] (T,) (`FlightData.nominal_drag_1_s`).
    """
    return rotor_drag_acceleration(rotation, np.stack([drag_1_s, drag_1_s], axis=1), velocity)  # rotor plane only


MAX_BRIDGED_GAP_SAMPLES = 3.0
"""Interpolation bridges holes (dropped or stale rows) of at most this many sample periods; longer holes are gaps."""


@dataclass(frozen=True)
class _Holes:
    """Grid samples inside holes too long to interpolate over, and the exclusion records of stale rows and gaps."""

    mask: np.ndarray
    exclusions: tuple[Exclusion, ...]


def _uniform(
    log: FlightLog,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, _Holes]:
    """Time from the start, positions, quaternions, thrust and velocities on a uniform grid, and the holes.

    A row equal to the previous one in every measured column while the time advances is not a
    measurement (real sensors never repeat to the last digit; a logger re-storing its last record
    does): it is dropped and its instant interpolated from its neighbours. Holes longer than
    `MAX_BRIDGED_GAP_SAMPLES` periods (logging gaps, long stale runs) are not interpolated over:
    their samples are excluded.
    """
    t = log.t - log.t[0]
    columns = [log.position, log.quaternion, log.thrust[:, None]] + ([log.velocity] if log.velocity is not None else [])
    values = np.concatenate(columns, axis=1)
    repeated = np.concatenate([[False], np.all(values[1:] == values[:-1], axis=1)])
    steps = np.diff(t)
    dt = float(np.median(steps))
    grid: np.ndarray
    if not repeated.any() and np.max(np.abs(steps - dt)) <= _GRID_JITTER_TOLERANCE * dt:
        grid = np.arange(t.shape[0]) * dt
        return grid, log.position, log.quaternion, log.thrust, log.velocity, _Holes(np.zeros(t.shape[0], bool), ())
    # Real logs (PX4 topics, mocap over Wi-Fi) jitter: interpolate onto the median period.
    keep = ~repeated
    t_kept = t[keep]
    grid = np.arange(int(t[-1] / dt) + 1) * dt

    def interp(values: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(grid, t_kept, values[keep][:, i]) for i in range(values.shape[1])], axis=1)

    # q and -q are one attitude: put consecutive quaternions in one hemisphere before interpolating them.
    flips = np.cumsum(np.concatenate([[0], np.sum(log.quaternion[1:] * log.quaternion[:-1], axis=1) < 0])) % 2
    continuous = np.where(flips[:, None] == 1, -log.quaternion, log.quaternion)
    previous = np.searchsorted(t, grid, side="right") - 1  # the command in force (zero-order hold)
    after = np.clip(np.searchsorted(t_kept, grid, side="left"), 1, t_kept.shape[0] - 1)
    hole = (t_kept[after] - t_kept[after - 1]) > MAX_BRIDGED_GAP_SAMPLES * dt
    records = []
    if repeated.any():
        stale_on_grid = repeated[np.clip(np.round(grid / dt).astype(int), 0, t.shape[0] - 1)] & ~hole
        records.append(exclusion(
            "stale_rows", f"{int(repeated.sum())} row(s) repeat the previous row exactly in every column (a logger "
            "storing an unchanged record): dropped and interpolated over (the samples stay in)",
            stale_on_grid, grid, dt))
    if hole.any():
        records.append(exclusion(
            "data_gap", f"no fresh sample for more than {MAX_BRIDGED_GAP_SAMPLES:g} sample periods (a logging gap or a "
            "long run of repeated rows): not interpolated over", hole, grid, dt))
    velocity = None if log.velocity is None else interp(log.velocity)
    holes = _Holes(hole, tuple(records))
    return grid, interp(log.position), quat_normalize(interp(continuous)), log.thrust[previous], velocity, holes


def _fill_edges(values: np.ndarray, half: int) -> np.ndarray:
    out = values.copy()
    out[:half] = values[half]
    out[values.shape[0] - half :] = values[values.shape[0] - half - 1]
    return out


def _check_positions(name: str, acceleration: np.ndarray, half: int) -> None:
    """Positions in millimetres make the motion implausible whatever the physics: refuse them."""
    inner = acceleration[half : acceleration.shape[0] - half]
    typical_acceleration = float(np.median(np.linalg.norm(inner, axis=1)))
    if typical_acceleration > _MAX_PLAUSIBLE_ACCELERATION_M_S2:
        raise FlightLogError(
            f"{name}: columns 'px,py,pz' imply a median acceleration of {typical_acceleration:.0f} m/s^2; "
            "positions must be metres (millimetres by mistake?)"
        )


def _check_velocity(name: str, logged: np.ndarray, derived: np.ndarray) -> None:
    """Velocity columns that are not the rate of the positions (another frame, another unit) are bad input.

    Compared where the vehicle moves (the positions' derivative above `_MIN_CHECKED_SPEED_M_S`): an
    estimator's lag or noise leaves tens of percent at most; a body-frame, NED or mm/s velocity leaves
    more than the motion itself (`_MAX_VELOCITY_MISMATCH`).

    Args:
        logged: the logged velocity, smoothed (T, 3); derived: the positions' SG derivative (T, 3).
    """
    valid = np.all(np.isfinite(logged) & np.isfinite(derived), axis=1)
    moving = valid & (np.linalg.norm(derived, axis=1) > _MIN_CHECKED_SPEED_M_S)
    if moving.sum() < 10:
        return
    mismatch = float(np.sqrt(np.mean(np.sum((logged[moving] - derived[moving]) ** 2, axis=1))
                             / np.mean(np.sum(derived[moving] ** 2, axis=1))))
    if mismatch > _MAX_VELOCITY_MISMATCH:
        raise FlightLogError(
            f"{name}: columns 'vx,vy,vz' differ from the rate of change of 'px,py,pz' by {100 * mismatch:.0f}% of the "
            "speed; they must be the world (ENU) velocity in m/s (body frame, NED or mm/s by mistake?)"
        )


def _check_thrust(
    name: str, thrust_acceleration: np.ndarray, specific_force: np.ndarray, *, converter: str | None, mass: float
) -> list[str]:
    """The thrust against what the motion needs, over the flight samples: refuse only a certain unit error.

    A thrust 3x off (`THRUST_RATIO_CERTAIN_ERROR`) is no vehicle's physics; a thrust 0.65 or 1.5x
    what the motion needs is (a thrust-model or mass mismatch, a payload): the analysis goes on
    and says so. `converter` names the tool that wrote the log from another format (sidecar
    "converter"): its thrust is newtons by construction, so a 3x mismatch there is a vehicle the
    multicopter thrust model does not describe (a VTOL's lift and pusher motors):
    `UnanalysableFlightError`.

    Args:
        thrust_acceleration: modelled T/m at the flight samples [m/s^2] (n,).
        specific_force: |a + g e3| at the same samples [m/s^2] (n,).
    """
    if thrust_acceleration.size == 0:
        return []
    ratio = float(np.median(thrust_acceleration) / np.median(specific_force))
    limit = THRUST_RATIO_CERTAIN_ERROR
    if not 1.0 / limit <= ratio <= limit and converter is not None:
        raise UnanalysableFlightError(
            f"{name}: the thrust converted by {converter} is {ratio:.2f} x the thrust the motion needs "
            "(m |a + g|), so the multicopter thrust model does not describe this flight (a VTOL, or a "
            "hover-thrust estimate that does not hold)"
        )
    if not 1.0 / limit <= ratio <= limit:
        raise FlightLogError(
            f"{name}: column 'thrust' is {ratio:.2f} x the thrust the motion needs (m g in hover, mass {mass} kg "
            "from the sidecar); it must be the collective thrust command in newtons (normalised 0..1 or grams "
            "by mistake, or a wrong 'mass'?)"
        )
    low, high = THRUST_RATIO_NOTEWORTHY
    if not low <= ratio <= high:
        return [f"column 'thrust' is {ratio:.2f} x the thrust the motion needs (m |a + g|, mass {mass} kg): "
                "expect a thrust-scale or mass mismatch in the result"]
    return []
