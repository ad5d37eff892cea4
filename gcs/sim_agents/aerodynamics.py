"""Rotor forces and moments in the Gazebo/PX4 motor-plugin form used by Gestelt (DESIGN §2).

Per rotor i with speed w_i (all in the body FLU frame, rotor axis = body z):
  - relative air velocity at the rotor, Gestelt eq. 11: V_rw,i = V_prop,i - V_wind, with
    V_prop,i = R^T v + Omega x r_i (body velocity plus the rotor's own motion about the CoM);
  - split into V_par,i (along the rotor axis) and V_perp,i (in the rotor plane);
  - thrust f_i = k_t w_i^2 * clip(1 - |V_par,i| / alpha, 0, 1) along +z (the plugin's linear
    thrust loss, zero thrust at |V_par| = alpha);
  - rotor drag, Gestelt eq. 12: F_i = -k_drag w_i V_perp,i, applied at the rotor (so it also
    yaws the body through r_i x F_i);
  - rolling moment, Gestelt eq. 13: M_i = -k_roll |w_i| V_perp,i. DESIGN §2 writes w_i^2, but
    the Gazebo plugin that defines rollingMomentCoefficient (gazebo_motor_model.cpp,
    "rolling_moment = -|w| * rolling_moment_coefficient * V_perp") is linear in w, and with the
    shipped k_roll = 1e-6 the squared form gives ~1.6 N m per m/s per rotor on NUSwarm, ten
    times its whole roll authority: we keep the plugin's form the coefficient was fitted for;
  - reaction torque tau_z = dir_i k_m k_t w_i^2 (the motor torque, not reduced by inflow, as in
    the plugin), and roll/pitch torques r_i x f_i e3, both through `VehicleParams.allocation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.vehicle import VehicleParams


@dataclass(frozen=True, slots=True)
class RotorWrench:
    """Total rotor force and torque on N bodies.

    Attributes:
        force: [N; FLU body], shape (N, 3) (thrust along z plus in-plane rotor drag).
        torque: [N m; FLU body], shape (N, 3) about the centre of mass.
        rotor_thrusts: thrust of each rotor [N], shape (N, 4), after inflow loss and `thrust_factor`.
    """

    force: np.ndarray
    torque: np.ndarray
    rotor_thrusts: np.ndarray


def rotor_wrench(
    air_velocity_body: np.ndarray,
    body_rates: np.ndarray,
    rotor_speeds: np.ndarray,
    *,
    params: VehicleParams,
    thrust_factor: np.ndarray | None = None,
) -> RotorWrench:
    """Forces and moments of the four rotors of N vehicles (Gestelt eq. 10-13).

    Args:
        air_velocity_body: velocity of the CoM relative to the air, R^T (v - v_wind) [m/s; FLU], shape (N, 3).
        body_rates: angular velocity Omega [rad/s; FLU], shape (N, 3).
        rotor_speeds: w_i [rad/s], shape (N, 4), >= 0.
        params: vehicle parameters.
        thrust_factor: extra multiplicative factor on every rotor's thrust (effects: thrust scale,
            ground effect, battery sag), shape (N,); None for 1.

    Returns:
        The total `RotorWrench`.
    """
    rx = params.rotor_positions[:, :, 0]
    ry = params.rotor_positions[:, :, 1]
    wx = body_rates[:, 0:1]
    wy = body_rates[:, 1:2]
    wz = body_rates[:, 2:3]
    # V_prop,i = v_body + Omega x r_i with r_i = (rx, ry, 0): Gestelt eq. 11 per rotor, shape (N, 4).
    v_perp_x = air_velocity_body[:, 0:1] - wz * ry
    v_perp_y = air_velocity_body[:, 1:2] + wz * rx
    v_par = air_velocity_body[:, 2:3] + wx * ry - wy * rx

    k_t = params.motor_constant[:, None]
    speed_squared = rotor_speeds * rotor_speeds
    static_thrust = k_t * speed_squared
    inflow_factor = np.clip(1.0 - np.abs(v_par) / params.zero_thrust_airspeed[:, None], 0.0, 1.0)
    thrusts = static_thrust * inflow_factor
    if thrust_factor is not None:
        thrusts = thrusts * thrust_factor[:, None]

    # Gestelt eq. 12: in-plane drag of each rotor, -k_drag w_i V_perp,i [N].
    drag_gain = params.rotor_drag_coefficient[:, None] * rotor_speeds
    drag_x = -drag_gain * v_perp_x
    drag_y = -drag_gain * v_perp_y
    # Gestelt eq. 13 in the plugin's form: -k_roll w_i V_perp,i [N m].
    roll_gain = params.rolling_moment_coefficient[:, None] * rotor_speeds

    allocation = params.allocation
    force = np.empty_like(air_velocity_body)
    force[:, 0] = drag_x.sum(axis=1)
    force[:, 1] = drag_y.sum(axis=1)
    force[:, 2] = thrusts.sum(axis=1)
    torque = np.empty_like(air_velocity_body)
    torque[:, 0] = (allocation[:, 1] * thrusts - roll_gain * v_perp_x).sum(axis=1)
    torque[:, 1] = (allocation[:, 2] * thrusts - roll_gain * v_perp_y).sum(axis=1)
    # Reaction torque from the unreduced thrust k_t w^2 (motor torque), plus r_i x F_i of the drag.
    torque[:, 2] = (allocation[:, 3] * static_thrust + rx * drag_y - ry * drag_x).sum(axis=1)
    return RotorWrench(force=force, torque=torque, rotor_thrusts=thrusts)
