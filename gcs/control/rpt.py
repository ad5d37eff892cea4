"""Robust Perfect Tracking with rotor-drag compensation (Gestelt eq. 4-5, DESIGN §3), the default.

The inner loop is treated as a double integrator and the outer law is

    a_sp = F_I ∫(P_r - P) dt + F_P (P_r - P) + F_V (V_r - V) + a_r - a_drag,

with, for each axis group (xy and z) and its (omega_n, zeta, k_i, eps),

    F_I = k_i omega_n^2 / eps^3,  F_P = (omega_n^2 + 2 zeta omega_n k_i) / eps^2,
    F_V = (2 zeta omega_n + k_i) / eps,

so the error dynamics are (s + k_i/eps)(s^2 + 2 zeta (omega_n/eps) s + (omega_n/eps)^2).
The drag the reference motion will meet is a_drag = -R_r D R_r^T V_r, R_r the attitude
the flatness map gives for a_r and the reference yaw, D = diag(d_x, d_y, 0) (the one drag
model, `gcs.sim_agents.drag`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from gcs.control.base import Controller, ControllerConfig, attitude_target_from_acceleration, broadcast_reference
from gcs.geometry import attitude_from_acceleration
from gcs.sim_agents.drag import rotor_drag_acceleration, rotor_drag_coefficient_1_s
from gcs.types import E3, GRAVITY_M_S2, AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import StrictModel, VehicleParams

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class RptAxisGains(StrictModel):
    """RPT design parameters of one axis group (Gestelt eq. 5)."""

    omega_n: PositiveFloat
    """Natural frequency of the complex pole pair at eps = 1 [rad/s]."""
    zeta: PositiveFloat
    """Damping ratio of that pair [-]."""
    k_i: NonNegativeFloat
    """Third (real) pole at eps = 1 [rad/s]; 0 removes the integral action."""
    eps: PositiveFloat
    """Tracking time-constant factor [-]: the poles scale by 1/eps."""


class RptConfig(ControllerConfig):
    """Gains of the RPT controller, as in `configs/controllers/rpt.yaml`."""

    controller: Literal["rpt"] = "rpt"
    xy: RptAxisGains
    z: RptAxisGains
    integral_limit_m_s2: PositiveFloat = 3.0
    """Anti-windup: the integral term F_I ∫e is clamped to this per axis [m/s^2]."""
    drag_compensation: bool = True
    """Add -a_drag = R_r D R_r^T V_r to the setpoint (Gestelt eq. 4)."""
    drag_coefficients_1_s: tuple[NonNegativeFloat, NonNegativeFloat] | None = None
    """(d_x, d_y) mass-normalised [1/s]; None takes 4 k_drag w_hover / m from the vehicle."""
    drag_thrust_scaling: bool = False
    """Scale d by sqrt(|a_r + g e3| / g): per-rotor drag k_drag w V grows with rotor speed w,
    and w ~ sqrt(thrust). An extension beyond Gestelt's constant D."""
    body_rate_feedforward: bool = True
    """Send body rates from the reference jerk (flatness) to the inner loop."""


@dataclass(frozen=True, slots=True)
class RptGains:
    """RPT gain matrices as diagonals over (x, y, z).

    Attributes:
        integral: F_I [1/s^3], shape (3,).
        position: F_P [1/s^2], shape (3,).
        velocity: F_V [1/s], shape (3,).
        integral_bound: largest |∫(P_r - P) dt| per axis [m s], shape (3,) (0 where F_I = 0).
    """

    integral: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    integral_bound: np.ndarray


def rpt_axis_gains(omega_n: float, zeta: float, k_i: float, eps: float) -> tuple[float, float, float]:
    """(F_I, F_P, F_V) of one axis group, Gestelt eq. 5."""
    f_i = k_i * omega_n**2 / eps**3
    f_p = (omega_n**2 + 2.0 * zeta * omega_n * k_i) / eps**2
    f_v = (2.0 * zeta * omega_n + k_i) / eps
    return f_i, f_p, f_v


def rpt_gains(config: RptConfig) -> RptGains:
    """The diagonal gains for (x, y, z) from the xy and z design parameters."""
    groups = (config.xy, config.xy, config.z)
    table = np.array([rpt_axis_gains(g.omega_n, g.zeta, g.k_i, g.eps) for g in groups])
    f_i = table[:, 0]
    bound = np.where(f_i > 0.0, config.integral_limit_m_s2 / np.where(f_i > 0.0, f_i, 1.0), 0.0)
    return RptGains(integral=f_i, position=table[:, 1], velocity=table[:, 2], integral_bound=bound)


def hover_drag_coefficients(params: VehicleParams) -> np.ndarray:
    """Mass-normalised rotor drag at hover, d = 4 k_drag w_hover / m [1/s], shape (N,) (RPT's d_x, d_y)."""
    return rotor_drag_coefficient_1_s(params.rotor_drag_coefficient, params.hover_rotor_speed, params.mass)


def rpt_acceleration(
    state: QuadState,
    reference: TrajectorySample,
    integral: np.ndarray,
    gains: RptGains,
    dt: float,
    *,
    drag_1_s: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The RPT acceleration setpoint (Gestelt eq. 4) and the stepped integrator.

    Args:
        state: N agents.
        reference: broadcast to (N, 3) / (N,).
        integral: ∫(P_r - P) dt so far [m s] (N, 3).
        gains: from `rpt_gains`.
        dt: control period [s].
        drag_1_s: (d_x, d_y) per agent [1/s] (N, 2) to compensate rotor drag; None: no compensation.

    Returns:
        (a_sp [m/s^2; ENU] (N, 3), new integral [m s] (N, 3), clamped to the anti-windup bound).
    """
    position_error = reference.position - state.position
    new_integral = np.clip(integral + position_error * dt, -gains.integral_bound, gains.integral_bound)
    acceleration = (
        gains.integral * new_integral
        + gains.position * position_error
        + gains.velocity * (reference.velocity - state.velocity)
        + reference.acceleration
    )
    if drag_1_s is not None:
        _, rotation = attitude_from_acceleration(reference.acceleration, reference.yaw)
        acceleration = acceleration - rotor_drag_acceleration(rotation, drag_1_s, reference.velocity)
    return acceleration, new_integral


class RptController(Controller):
    """RPT outer loop (the default controller) with its integrator per agent."""

    name = "rpt"
    config: RptConfig

    def __init__(self, params: VehicleParams, config: RptConfig) -> None:
        super().__init__(params, config)
        self.gains = rpt_gains(config)
        self._integral: np.ndarray | None = None

    @property
    def integral(self) -> np.ndarray | None:
        """∫(P_r - P) dt per agent [m s] (N, 3), None before the first call."""
        return None if self._integral is None else self._integral.copy()

    def drag_coefficients(self, reference: TrajectorySample) -> np.ndarray | None:
        """(d_x, d_y) per agent [1/s] (N, 2) used for compensation, None when it is off."""
        if not self.config.drag_compensation:
            return None
        count = reference.position.shape[0]
        if self.config.drag_coefficients_1_s is not None:
            drag = np.broadcast_to(np.asarray(self.config.drag_coefficients_1_s, dtype=float), (count, 2))
        else:
            hover = np.broadcast_to(hover_drag_coefficients(self.params), (count,))
            drag = np.stack([hover, hover], axis=1)
        if self.config.drag_thrust_scaling:
            thrust_ratio = np.linalg.norm(reference.acceleration + GRAVITY_M_S2 * E3, axis=1) / GRAVITY_M_S2
            drag = drag * np.sqrt(thrust_ratio)[:, None]
        return drag

    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget:
        count = state.count
        reference = broadcast_reference(reference, count)
        if self._integral is None or self._integral.shape[0] != count:
            self._integral = np.zeros((count, 3))
        drag = self.drag_coefficients(reference)
        acceleration, self._integral = rpt_acceleration(state, reference, self._integral, self.gains, dt, drag_1_s=drag)
        jerk = None
        if self.config.body_rate_feedforward:
            jerk = reference.jerk
            if drag is not None:
                # d/dt of the compensation R_r D R_r^T V_r, neglecting the rotation of R_r.
                _, rotation = attitude_from_acceleration(reference.acceleration, reference.yaw)
                jerk = jerk - rotor_drag_acceleration(rotation, drag, reference.acceleration)
        return attitude_target_from_acceleration(
            acceleration, reference, self.params, max_tilt_rad=self.config.max_tilt_rad, jerk=jerk
        )

    def reset(self, mask: np.ndarray | None = None) -> None:
        if self._integral is None:
            return
        if mask is None:
            self._integral[:] = 0.0
        else:
            self._integral[np.asarray(mask, dtype=bool)] = 0.0
