"""Bounded (nested-saturation) tracking control (APF-3D, DESIGN §3).

    nu = -m [L1 tanh(K1 e_p + K2 e_v) + L2 tanh(K2 e_v)] + m a_ref + m g e3,   u1 = |nu|

with e = actual - reference, tanh per axis. Near zero error it is a PD with
k_p = L1 K1 and k_d = (L1 + L2) K2 (both > 0, so it converges); far from the
reference the correction is at most L1 + L2 per axis. The attitude comes from nu and
psi_d by the flatness map and goes to the inner loop.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from gcs.control.base import Controller, ControllerConfig, attitude_target_from_acceleration, broadcast_reference
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]


class BoundedConfig(ControllerConfig):
    """Gains of the bounded controller, as in `configs/controllers/bounded.yaml`."""

    controller: Literal["bounded"] = "bounded"
    outer_bound_m_s2: PositiveFloat
    """L1: saturation level of the position-and-velocity term [m/s^2]."""
    inner_bound_m_s2: PositiveFloat
    """L2: saturation level of the velocity term [m/s^2]."""
    position_gain_1_m: PositiveFloat
    """K1 [1/m]."""
    velocity_gain_s_m: PositiveFloat
    """K2 [s/m]."""
    body_rate_feedforward: bool = False
    """Send body rates from the reference jerk (not in APF-3D)."""


def bounded_acceleration(state: QuadState, reference: TrajectorySample, config: BoundedConfig) -> np.ndarray:
    """nu / m - g e3: the acceleration setpoint [m/s^2; ENU] (N, 3) of the bounded law."""
    e_p = state.position - reference.position
    e_v = state.velocity - reference.velocity
    correction = config.outer_bound_m_s2 * np.tanh(
        config.position_gain_1_m * e_p + config.velocity_gain_s_m * e_v
    ) + config.inner_bound_m_s2 * np.tanh(config.velocity_gain_s_m * e_v)
    return reference.acceleration - correction


class BoundedController(Controller):
    """APF-3D's tanh-bounded position controller."""

    name = "bounded"
    config: BoundedConfig

    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget:
        reference = broadcast_reference(reference, state.count)
        acceleration = bounded_acceleration(state, reference, self.config)
        jerk = reference.jerk if self.config.body_rate_feedforward else None
        return attitude_target_from_acceleration(
            acceleration, reference, self.params, max_tilt_rad=self.config.max_tilt_rad, jerk=jerk
        )
