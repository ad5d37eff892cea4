"""PD position control linearised about hover (PD-shapes, DESIGN §3).

    r_des'' = r_T'' + k_d (r_T' - r') + k_p (r_T - r)
    phi_des   = (a1 sin psi - a2 cos psi) / g
    theta_des = (a1 cos psi + a2 sin psi) / g
    u1 = m (g + a3)

In ENU/FLU with ZYX Euler angles a positive pitch tilts body z toward body +x and a
positive roll toward body -y, so at psi = 0 an east acceleration a1 > 0 needs
theta > 0 and a north one a2 > 0 needs phi < 0: the formulas hold as written.
Being small-angle, the law over-tilts at high acceleration (a / g rad instead of
atan(a / g)) and loses height (u1 ignores the tilt); the tilt limit clips the angles.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from gcs.control.base import Controller, ControllerConfig, broadcast_reference, per_agent
from gcs.geometry import quat_from_euler
from gcs.types import GRAVITY_M_S2, AttitudeTarget, QuadState, TrajectorySample

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
PositiveVector3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class PdConfig(ControllerConfig):
    """Gains of the PD controller, as in `configs/controllers/pd.yaml`."""

    controller: Literal["pd"] = "pd"
    position_gain_1_s2: PositiveVector3
    """k_p per axis (x, y, z) [1/s^2]."""
    velocity_gain_1_s: PositiveVector3
    """k_d per axis (x, y, z) [1/s]."""
    thrust_tilt_compensation: bool = False
    """Divide u1 by cos(phi) cos(theta) so the vertical thrust stays m (g + a3) when tilted
    (not in PD-shapes, which keeps u1 = m (g + a3))."""


def pd_acceleration(
    state: QuadState, reference: TrajectorySample, position_gain: np.ndarray, velocity_gain: np.ndarray
) -> np.ndarray:
    """r_des'' = r_T'' + k_d (r_T' - r') + k_p (r_T - r) [m/s^2; ENU] (N, 3)."""
    return (
        reference.acceleration
        + velocity_gain * (reference.velocity - state.velocity)
        + position_gain * (reference.position - state.position)
    )


def pd_roll_pitch(acceleration: np.ndarray, yaw_rad: np.ndarray, max_tilt_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Small-angle roll and pitch [rad] (N,) for a horizontal acceleration, clipped to the tilt limit."""
    a1, a2 = acceleration[:, 0], acceleration[:, 1]
    roll = (a1 * np.sin(yaw_rad) - a2 * np.cos(yaw_rad)) / GRAVITY_M_S2
    pitch = (a1 * np.cos(yaw_rad) + a2 * np.sin(yaw_rad)) / GRAVITY_M_S2
    return np.clip(roll, -max_tilt_rad, max_tilt_rad), np.clip(pitch, -max_tilt_rad, max_tilt_rad)


class PdController(Controller):
    """PD-shapes position controller; the inner loop does the attitude PD."""

    name = "pd"
    config: PdConfig

    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget:
        count = state.count
        reference = broadcast_reference(reference, count)
        acceleration = pd_acceleration(
            state,
            reference,
            np.asarray(self.config.position_gain_1_s2),
            np.asarray(self.config.velocity_gain_1_s),
        )
        roll, pitch = pd_roll_pitch(acceleration, reference.yaw, self.config.max_tilt_rad)
        thrust = per_agent(self.params.mass, count) * (GRAVITY_M_S2 + acceleration[:, 2])
        if self.config.thrust_tilt_compensation:
            thrust = thrust / (np.cos(roll) * np.cos(pitch))
        thrust = np.clip(thrust, 0.0, per_agent(self.params.max_thrust, count))
        return AttitudeTarget(
            thrust=thrust,
            quaternion=quat_from_euler(roll, pitch, reference.yaw),
            body_rates=np.zeros((count, 3)),
            acceleration=acceleration,
        )
