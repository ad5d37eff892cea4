"""Geometric tracking control on SE(3) (Lee, Leok & McClamroch 2010; IGCSF; DESIGN §3).

    e_p = P - P_d,  e_v = V - V_d
    F_d = -k_p e_p - k_v e_v + m g e3 + m a_d,     f = F_d . R e3
    z_d = F_d / |F_d|,  y_d = z_d x (cos psi, sin psi, 0) / |.|,  x_d = y_d x z_d
    e_R = 1/2 (R_d^T R - R^T R_d)^vee,  e_w = w - R^T R_d w_d
    M = -k_R e_R - k_w e_w + w x J w - J (w^ R^T R_d w_d - R^T R_d w_d')

The command carries the torque M, which the simulator applies in place of its own
attitude and rate loops, and R_d as the quaternion for inner loops that need one.
w_d comes from the reference jerk by differential flatness; w_d' is taken as zero (the
references carry no snap).

Gain scaling: IGCSF's gains (k_p 2 N/m, k_v 2 N s/m, k_R 0.4 N m/rad, k_w 0.08 N m s/rad)
are for m_ref = 1 kg and J_ref = diag(0.0081, 0.0081, 0.0142) kg m^2. They are scaled as
k_p m / m_ref, k_v m / m_ref and, per body axis, k_R J_i / J_ref,i, k_w J_i / J_ref,i,
which keeps the closed-loop poles (k_p / m, k_R / J, ...) of the paper on any vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from gcs.control.base import (
    Controller,
    ControllerConfig,
    body_rates_from_jerk,
    broadcast_reference,
    limit_tilt,
    per_agent,
)
from gcs.geometry import attitude_from_acceleration, hat, quat_to_rotation, rotation_to_quat, vee
from gcs.types import E3, GRAVITY_M_S2, AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import VehicleParams

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
PositiveVector3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class GeometricConfig(ControllerConfig):
    """Gains of the SE(3) controller for a reference vehicle, as in `configs/controllers/geometric.yaml`."""

    controller: Literal["geometric"] = "geometric"
    position_gain_n_m: PositiveFloat = 2.0
    """k_p for the reference vehicle [N/m]."""
    velocity_gain_n_s_m: PositiveFloat = 2.0
    """k_v for the reference vehicle [N s/m]."""
    attitude_gain_n_m_rad: PositiveFloat = 0.4
    """k_R for the reference vehicle [N m/rad]."""
    rate_gain_n_m_s_rad: PositiveFloat = 0.08
    """k_w for the reference vehicle [N m s/rad]."""
    reference_mass_kg: PositiveFloat = 1.0
    """Mass the gains were tuned for [kg]."""
    reference_inertia_kg_m2: PositiveVector3 = (0.0081, 0.0081, 0.0142)
    """Principal inertia the gains were tuned for [kg m^2]."""


@dataclass(frozen=True, slots=True)
class GeometricGains:
    """Gains scaled to N vehicles: position [N/m] and velocity [N s/m] (N,), attitude [N m/rad]
    and rate [N m s/rad] (N, 3) per body axis."""

    position: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray
    rate: np.ndarray


def scaled_gains(config: GeometricConfig, params: VehicleParams) -> GeometricGains:
    """The paper's gains scaled by m / m_ref and J / J_ref (see the module docstring)."""
    mass_ratio = params.mass / config.reference_mass_kg
    inertia_ratio = params.inertia / np.asarray(config.reference_inertia_kg_m2)
    return GeometricGains(
        position=config.position_gain_n_m * mass_ratio,
        velocity=config.velocity_gain_n_s_m * mass_ratio,
        attitude=config.attitude_gain_n_m_rad * inertia_ratio,
        rate=config.rate_gain_n_m_s_rad * inertia_ratio,
    )


def geometric_control(
    state: QuadState,
    reference: TrajectorySample,
    gains: GeometricGains,
    mass: np.ndarray,
    inertia: np.ndarray,
    max_tilt_rad: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Thrust and moment of the SE(3) law.

    Args:
        state: N agents.
        reference: broadcast to (N, 3) / (N,).
        gains: scaled to the agents, rows (N,) or (1,).
        mass: [kg] (N,).
        inertia: principal moments [kg m^2] (N, 3).
        max_tilt_rad: tilt limit on F_d [rad].

    Returns:
        thrust f [N] (N,), moment M [N m; FLU] (N, 3), desired attitude R_d (N, 3, 3), desired
        body rates w_d [rad/s; desired body frame] (N, 3) and the acceleration setpoint
        F_d / m - g e3 [m/s^2; ENU] (N, 3).
    """
    count = state.count
    e_p = state.position - reference.position
    e_v = state.velocity - reference.velocity
    force = (
        -per_agent(gains.position, count)[:, None] * e_p
        - per_agent(gains.velocity, count)[:, None] * e_v
        + mass[:, None] * (GRAVITY_M_S2 * E3 + reference.acceleration)
    )
    thrust_acceleration = limit_tilt(force / mass[:, None], max_tilt_rad)
    acceleration = thrust_acceleration - GRAVITY_M_S2 * E3
    thrust_norm, R_d = attitude_from_acceleration(acceleration, reference.yaw)
    R = quat_to_rotation(state.quaternion)
    thrust = mass * np.sum(thrust_acceleration * R[:, :, 2], axis=1)

    w = state.body_rates
    w_d = body_rates_from_jerk(R_d, thrust_norm, reference.jerk, reference.yaw, reference.yaw_rate)
    R_t_R_d = np.einsum("nji,njk->nik", R, R_d)
    w_d_in_body = np.einsum("nij,nj->ni", R_t_R_d, w_d)
    e_R = 0.5 * vee(np.swapaxes(R_t_R_d, 1, 2) - R_t_R_d)
    e_w = w - w_d_in_body
    J_w = inertia * w
    # w_d' = 0: the term J R^T R_d w_d' drops out.
    moment = (
        -per_agent(gains.attitude, count) * e_R
        - per_agent(gains.rate, count) * e_w
        + np.cross(w, J_w)
        - inertia * np.einsum("nij,nj->ni", hat(w), w_d_in_body)
    )
    return thrust, moment, R_d, w_d, acceleration


class GeometricController(Controller):
    """SE(3) controller outputting thrust, torque and the desired attitude."""

    name = "geometric"
    config: GeometricConfig

    def __init__(self, params: VehicleParams, config: GeometricConfig) -> None:
        super().__init__(params, config)
        self.gains = scaled_gains(config, params)

    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget:
        count = state.count
        reference = broadcast_reference(reference, count)
        mass = per_agent(self.params.mass, count)
        thrust, moment, R_d, w_d, acceleration = geometric_control(
            state, reference, self.gains, mass, per_agent(self.params.inertia, count), self.config.max_tilt_rad
        )
        return AttitudeTarget(
            thrust=np.clip(thrust, 0.0, per_agent(self.params.max_thrust, count)),
            quaternion=rotation_to_quat(R_d),
            body_rates=w_d,
            acceleration=acceleration,
            torque=moment,
        )
