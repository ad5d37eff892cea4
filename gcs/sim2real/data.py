"""Flight logs -> arrays the gap analysis works on (pure: takes FlightLog objects, no file I/O).

`prepare_flight` checks a log for likely unit mistakes (raising `FlightLogError` naming the
file and column), puts it on a uniform time grid, estimates velocity and the matched-filtered
acceleration from the positions, and computes the nominal thrust the vehicle actually
produces for the logged command (its own motor lag when a vehicle config is given).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.flightlog import FlightLog, FlightLogError, UnanalysableFlightError
from gcs.geometry import quat_normalize, quat_to_rotation
from gcs.sim2real.signals import DerivativeFilter, correlate_at, correlate_valid, derivative_filter, position_noise_std
from gcs.sim_agents.drag import rotor_drag_acceleration, rotor_drag_coefficient_1_s
from gcs.types import GRAVITY_M_S2
from gcs.vehicle import ROTOR_COUNT, VehicleConfig

DEFAULT_WINDOW_S = 0.25
"""Savitzky-Golay window [s]: ~0.02 m/s^2 acceleration noise for 1 mm mocap noise at 100 Hz."""
DEFAULT_EVAL_RATE_HZ = 20.0
"""Rate [Hz] at which filtered signals are compared (the filter passes little above ~6 Hz)."""
AIRBORNE_MIN_HEIGHT_M = 0.03
"""Samples whose filter window touches a height below this are ground contact, not flight."""
_GRID_JITTER_TOLERANCE = 0.01
_THRUST_RATIO_RANGE = (0.6, 1.6)
_MAX_PLAUSIBLE_ACCELERATION_M_S2 = 60.0
_MIN_UPRIGHT_COSINE = 0.3
_MIN_TILT_ACCELERATION_M_S2 = 0.3
_MIN_ATTITUDE_CORRELATION = 0.5
_MAX_STEADY_LEAN_ACCELERATION_M_S2 = 3.0
"""A steady horizontal thrust component this large (a ~17 deg lean) is a convention error, not wind."""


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
        index: evaluation sample indices (M,), decimated, inside the filter window, airborne.
        measured: matched-filtered measured acceleration at `index` [m/s^2], (M, 3).
        filter: the derivative filter used.
        noise_position_m: estimated mocap noise std [m].
        noise_acceleration_m_s2: its std after the SG second derivative [m/s^2] per axis.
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
    """Check a log, resample it to a uniform grid and estimate its accelerations (see module doc)."""
    nominal = nominal or NominalModel()
    name = log.source or "<flight log>"
    t, position, quaternion, thrust_command, velocity_logged = _uniform(log)
    dt = float(t[1] - t[0])
    filt = derivative_filter(window_s, dt)
    if t.shape[0] < filt.window + 2:
        raise FlightLogError(f"{name}: {t.shape[0]} samples; the analysis needs at least {filt.window + 2}")
    rotation = quat_to_rotation(quat_normalize(quaternion))
    velocity = correlate_valid(position, filt.first)
    if velocity_logged is not None:
        velocity = correlate_valid(velocity_logged, filt.smooth)
    velocity = _fill_edges(velocity, filt.half)
    acceleration_all = correlate_valid(position, filt.second)
    height = position[:, 2] - ground_z_m
    thrust = nominal_thrust(thrust_command, dt, nominal)
    hover_speed = np.sqrt(np.maximum(thrust, 0.0) / (ROTOR_COUNT * nominal.motor_constant)) if (
        nominal.motor_constant > 0
    ) else np.zeros_like(thrust)
    drag = rotor_drag_coefficient_1_s(nominal.rotor_drag_coefficient, hover_speed, log.mass)
    _check_units(name, log.mass, position, rotation, thrust_command, velocity, acceleration_all, filt.half,
                 nominal_drag_acceleration(rotation, velocity, drag), converter=log.meta.get("converter"))

    step = max(round(1.0 / (eval_rate_hz * dt)), 1)
    candidates = np.arange(filt.window, t.shape[0] - filt.window, step)
    grounded = height < AIRBORNE_MIN_HEIGHT_M
    near_ground = correlate_valid(grounded.astype(float)[:, None], np.ones(filt.window))[:, 0] > 0
    index = candidates[~near_ground[candidates]]
    if index.size < 10:
        raise UnanalysableFlightError(
            f"{name}: column 'pz': fewer than 10 airborne samples (is the vehicle flying?)"
        )

    axial_speed = np.abs(np.einsum("ti,ti->t", rotation[:, :, 2], velocity))
    inflow = np.clip(1.0 - axial_speed / nominal.zero_thrust_airspeed_m_s, 0.0, 1.0)
    others = (
        np.stack([np.stack([np.interp(t, o.t - log.t[0], o.position[:, i]) for i in range(3)], 1) for o in neighbours])
        if neighbours
        else np.zeros((0, t.shape[0], 3))
    )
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
        neighbours=others,
        index=index,
        measured=acceleration_all[index],
        filter=filt,
        noise_position_m=position_noise_std(position),
        noise_acceleration_m_s2=position_noise_std(position) * float(np.linalg.norm(filt.second)),
    )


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


def _uniform(log: FlightLog) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Time from the start, positions, quaternions, thrust and velocities on a uniform grid."""
    t = log.t - log.t[0]
    steps = np.diff(t)
    dt = float(np.median(steps))
    grid: np.ndarray
    if np.max(np.abs(steps - dt)) <= _GRID_JITTER_TOLERANCE * dt:
        grid = np.arange(t.shape[0]) * dt
        return grid, log.position, log.quaternion, log.thrust, log.velocity
    # Real logs (PX4 topics, mocap over Wi-Fi) jitter: interpolate onto the median period.
    grid = np.arange(int(t[-1] / dt) + 1) * dt

    def interp(values: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(grid, t, values[:, i]) for i in range(values.shape[1])], axis=1)

    previous = np.searchsorted(t, grid, side="right") - 1  # the command in force (zero-order hold)
    velocity = None if log.velocity is None else interp(log.velocity)
    return grid, interp(log.position), quat_normalize(interp(log.quaternion)), log.thrust[previous], velocity


def _fill_edges(values: np.ndarray, half: int) -> np.ndarray:
    out = values.copy()
    out[:half] = values[half]
    out[values.shape[0] - half :] = values[values.shape[0] - half - 1]
    return out


def _check_units(
    name: str,
    mass: float,
    position: np.ndarray,
    rotation: np.ndarray,
    thrust: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    half: int,
    nominal_drag: np.ndarray,
    converter: str | None = None,
) -> None:
    """Raise FlightLogError for the usual unit and convention mistakes, naming the column.

    `converter` names the tool that wrote the log from another format (the sidecar's
    "converter"): its thrust is in newtons by construction, so a thrust that does not carry
    the vehicle is not a unit mistake but a vehicle the multicopter thrust model does not
    describe (a VTOL's lift and pusher motors, a wrong hover-thrust estimate):
    `UnanalysableFlightError`.

    The attitude checks compare the motion with what the nominal model predicts from the logged
    attitude: thrust tilt plus the nominal rotor drag `nominal_drag` [m/s^2] (T, 3). Without the
    drag, a vehicle whose nominal drag is large (literature Crazyflie: ~0.8 m/s^2 per m/s) leans
    into it in steady flight, and that honest lean looked like a quaternion-order error.
    """
    inner = acceleration[half : acceleration.shape[0] - half]
    typical_acceleration = float(np.median(np.linalg.norm(inner, axis=1)))
    if typical_acceleration > _MAX_PLAUSIBLE_ACCELERATION_M_S2:
        raise FlightLogError(
            f"{name}: columns 'px,py,pz' imply a median acceleration of {typical_acceleration:.0f} m/s^2; "
            "positions must be metres (millimetres by mistake?)"
        )
    upright = float(np.median(rotation[:, 2, 2]))
    if upright < _MIN_UPRIGHT_COSINE:
        raise FlightLogError(
            f"{name}: columns 'qw,qx,qy,qz' put the body z axis {math.degrees(math.acos(max(-1, upright))):.0f} deg "
            "from vertical for most of the flight; expected scalar-first (w, x, y, z) body(FLU)->world "
            "(xyzw order or NED/FRD by mistake?)"
        )
    predicted = rotation[:, :2, 2] * (thrust / mass)[:, None] + nominal_drag[:, :2]  # horizontal, nominal model
    valid = np.isfinite(acceleration[:, 0])
    # Thrust against what the motion needs, m |a + g e3| (m g in hover), over the whole flight.
    needed = mass * np.linalg.norm(acceleration[valid] + np.array([0.0, 0.0, GRAVITY_M_S2]), axis=1)
    ratio = float(np.median(thrust[valid] / np.maximum(needed, 1e-9)))
    low, high = _THRUST_RATIO_RANGE
    if not low <= ratio <= high and converter is not None:
        raise UnanalysableFlightError(
            f"{name}: the thrust converted by {converter} is {ratio:.2f} x the thrust the motion needs "
            "(m |a + g|), so the multicopter thrust model does not describe this flight (a VTOL, or a "
            "hover-thrust estimate that does not hold)"
        )
    if not low <= ratio <= high:
        raise FlightLogError(
            f"{name}: column 'thrust' is {ratio:.2f} x the thrust the motion needs (m g in hover, mass {mass} kg "
            "from the sidecar); it must be the collective thrust command in newtons (normalised 0..1 or grams "
            "by mistake, or a wrong 'mass'?)"
        )
    lean = float(np.linalg.norm(predicted[valid].mean(axis=0) - acceleration[valid, :2].mean(axis=0)))
    if lean > _MAX_STEADY_LEAN_ACCELERATION_M_S2:
        raise FlightLogError(
            f"{name}: columns 'qw,qx,qy,qz' lean the thrust by a steady {lean:.1f} m/s^2 that the motion does not "
            "show; expected scalar-first (w, x, y, z) body(FLU)->world (xyzw order or world->body by mistake?)"
        )
    # Per-axis means removed: a steady tilt against wind legitimately moves nothing.
    measured_h = (acceleration[valid, :2] - acceleration[valid, :2].mean(axis=0)).ravel()
    predicted_h = (predicted[valid] - predicted[valid].mean(axis=0)).ravel()
    if np.mean(predicted_h**2) > _MIN_TILT_ACCELERATION_M_S2**2 and np.std(measured_h) > 0:
        correlation = float(np.corrcoef(measured_h, predicted_h)[0, 1])
        if correlation < _MIN_ATTITUDE_CORRELATION:
            raise FlightLogError(
                f"{name}: columns 'qw,qx,qy,qz' do not explain the horizontal acceleration (correlation "
                f"{correlation:.2f} between measured and thrust-tilt acceleration); expected scalar-first (w, x, y, z) "
                "body(FLU)->world (xyzw order, world->body or NED by mistake?)"
            )
