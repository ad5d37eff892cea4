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
    the plugin, nor by the effect thrust factors), and roll/pitch torques r_i x f_i e3 of the
    applied thrust, both through the rows of `VehicleParams.allocation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.vehicle import VehicleParams

_ONES4 = np.ones(4)
"""Row sums over the four rotors as a matrix-vector product: much faster than .sum(axis=1) on (N, 4)."""


@dataclass(frozen=True, slots=True)
class RotorConstants:
    """Per-agent rotor constants laid out for the hot path (contiguous (N, 4) and (N, 1) arrays).

    Attributes:
        rotor_x, rotor_y: rotor positions [m; FLU], shape (N, 4).
        roll_arm, pitch_arm, yaw_moment: allocation rows 1-3 (tau per newton of rotor thrust), (N, 4).
        motor_constant: k_t, (N, 1); negative_drag: -k_drag, (N, 1); negative_rolling: -k_roll, (N, 1).
        negative_inverse_zero_thrust_airspeed: -1 / alpha [s/m], (N, 1).
    """

    rotor_x: np.ndarray
    rotor_y: np.ndarray
    roll_arm: np.ndarray
    pitch_arm: np.ndarray
    yaw_moment: np.ndarray
    motor_constant: np.ndarray
    negative_drag: np.ndarray
    negative_rolling: np.ndarray
    negative_inverse_zero_thrust_airspeed: np.ndarray

    @staticmethod
    def from_params(params: VehicleParams) -> RotorConstants:
        def rows(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(a, dtype=float)

        return RotorConstants(
            rotor_x=rows(params.rotor_positions[:, :, 0]),
            rotor_y=rows(params.rotor_positions[:, :, 1]),
            roll_arm=rows(params.allocation[:, 1]),
            pitch_arm=rows(params.allocation[:, 2]),
            yaw_moment=rows(params.allocation[:, 3]),
            motor_constant=rows(params.motor_constant[:, None]),
            negative_drag=rows(-params.rotor_drag_coefficient[:, None]),
            negative_rolling=rows(-params.rolling_moment_coefficient[:, None]),
            negative_inverse_zero_thrust_airspeed=rows(-1.0 / params.zero_thrust_airspeed[:, None]),
        )


@dataclass(frozen=True, slots=True)
class RotorWrench:
    """Total rotor force and torque on N bodies.

    Attributes:
        force: [N; FLU body], shape (N, 3) (thrust along z plus in-plane rotor drag); a column-major view.
        torque: [N m; FLU body], shape (N, 3) about the centre of mass; a column-major view.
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
    rotor: RotorConstants,
    thrust_factor: np.ndarray | None = None,
) -> RotorWrench:
    """Forces and moments of the four rotors of N vehicles (Gestelt eq. 10-13).

    Args:
        air_velocity_body: velocity of the CoM relative to the air, R^T (v - v_wind) [m/s; FLU], shape (N, 3).
        body_rates: angular velocity Omega [rad/s; FLU], shape (N, 3).
        rotor_speeds: w_i [rad/s], shape (N, 4), >= 0.
        rotor: per-agent rotor constants (`RotorConstants.from_params`).
        thrust_factor: extra multiplicative factor on every rotor's thrust (effects: thrust scale,
            ground effect, battery sag), shape (N,); None for 1.

    Returns:
        The total `RotorWrench`.
    """
    rx, ry = rotor.rotor_x, rotor.rotor_y
    n = rotor_speeds.shape[0]
    # One scratch block for the six per-rotor terms that are summed over the rotors, so that the
    # six sums are a single matrix-vector product (row sums of (N, 4) arrays are slow in numpy).
    terms = np.empty((6, n, 4))
    drag_x, drag_y, thrusts, roll_torque, pitch_torque, yaw_torque = terms
    wx = body_rates[:, 0:1]
    wy = body_rates[:, 1:2]
    wz = body_rates[:, 2:3]
    # V_prop,i = v_body + Omega x r_i with r_i = (rx, ry, 0): Gestelt eq. 11 per rotor, shape (N, 4).
    v_perp_x = air_velocity_body[:, 0:1] - wz * ry
    v_perp_y = air_velocity_body[:, 1:2] + wz * rx
    v_par = air_velocity_body[:, 2:3] + wx * ry - wy * rx

    static_thrust = rotor_speeds * rotor_speeds
    static_thrust *= rotor.motor_constant
    # Plugin thrust loss: clip(1 - |V_par| / alpha, 0, 1); the upper bound holds since |V_par| >= 0.
    inflow_factor = np.abs(v_par, out=v_par)
    inflow_factor *= rotor.negative_inverse_zero_thrust_airspeed
    inflow_factor += 1.0
    np.maximum(inflow_factor, 0.0, out=inflow_factor)
    np.multiply(static_thrust, inflow_factor, out=thrusts)
    if thrust_factor is not None:
        thrusts *= thrust_factor[:, None]

    # Gestelt eq. 12: in-plane drag of each rotor, -k_drag w_i V_perp,i [N].
    drag_gain = rotor.negative_drag * rotor_speeds
    np.multiply(drag_gain, v_perp_x, out=drag_x)
    np.multiply(drag_gain, v_perp_y, out=drag_y)
    # Gestelt eq. 13 in the plugin's form: -k_roll w_i V_perp,i [N m]; with the thrust torques r_i x f_i e3.
    roll_gain = rotor.negative_rolling * rotor_speeds
    np.multiply(rotor.roll_arm, thrusts, out=roll_torque)
    roll_torque += roll_gain * v_perp_x
    np.multiply(rotor.pitch_arm, thrusts, out=pitch_torque)
    pitch_torque += roll_gain * v_perp_y
    # Reaction torque from the unreduced thrust k_t w^2 (motor torque), plus r_i x F_i of the drag.
    np.multiply(rotor.yaw_moment, static_thrust, out=yaw_torque)
    yaw_torque += rx * drag_y
    yaw_torque -= ry * drag_x

    sums = terms.reshape(6 * n, 4) @ _ONES4
    sums = sums.reshape(6, n)
    force = sums[0:3].T
    torque = sums[3:6].T
    return RotorWrench(force=force, torque=torque, rotor_thrusts=thrusts)
