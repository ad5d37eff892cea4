"""The controller interface and the pieces the controllers share (DESIGN §3).

A controller turns the states of N agents and their references into an
`AttitudeTarget` for the inner loop. The laws themselves are pure functions over
(N, ...) arrays in the sibling modules; the classes here only hold gains and the
integrator state between calls. Frames: world ENU, body FLU, quaternions wxyz
body->world.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Annotated, ClassVar

import numpy as np
from pydantic import Field

from gcs.geometry import attitude_from_acceleration, rotation_to_quat
from gcs.types import E3, GRAVITY_M_S2, AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import StrictModel, VehicleParams

DEFAULT_MAX_TILT_RAD = math.radians(65.0)
"""Default tilt limit [rad]; the Gestelt circle (13.5 m/s^2) needs 54 degrees plus feedback margin."""

MIN_VERTICAL_THRUST_M_S2 = 0.2 * GRAVITY_M_S2
"""Floor of the vertical component of the thrust acceleration a + g e3 [m/s^2]: a controller
never asks for thrust pointing below the horizon, even when falling far behind a reference."""

_EPS = 1e-9

TiltAngle = Annotated[float, Field(gt=0.0, lt=math.pi / 2, allow_inf_nan=False)]


class ControllerConfig(StrictModel):
    """Settings every controller has; each controller's config extends it."""

    max_tilt_rad: TiltAngle = DEFAULT_MAX_TILT_RAD
    """Largest angle between the commanded thrust and world up [rad]."""


class Controller(ABC):
    """One tracking controller for N agents: reference + state -> attitude target.

    Args:
        params: the vehicles (one row per agent, or one row shared by all agents).
        config: the controller's validated gains.
    """

    name: ClassVar[str]

    def __init__(self, params: VehicleParams, config: ControllerConfig) -> None:
        self.params = params
        self.config = config

    @abstractmethod
    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget:
        """The command for N agents.

        Args:
            state: the agents now, arrays (N, ...).
            reference: where they should be, shapes (N, 3) / (N,) or (3,) / () for all agents.
            dt: time since the previous call [s] (the control period); integrators step by it.
        """

    def reset(self, mask: np.ndarray | None = None) -> None:  # noqa: B027 - stateless controllers keep this no-op
        """Forget the integrator state of the agents selected by `mask` (N,) bool (all when None)."""


def broadcast_reference(reference: TrajectorySample, count: int) -> TrajectorySample:
    """The reference with arrays shaped (N, 3) and (N,); a single-agent reference is shared."""
    agent_axes = np.ndim(reference.position) - 1  # 0 for one reference shared by all, 1 for one per agent

    def broadcast(a: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(a, dtype=float), (count, *np.shape(a)[agent_axes:]))

    return reference.map(broadcast)


def per_agent(values: np.ndarray, count: int) -> np.ndarray:
    """Vehicle parameters (1,) or (N,) (or (1, 3) / (N, 3)) broadcast to N agents."""
    values = np.asarray(values, dtype=float)
    if values.shape[0] not in (1, count):
        raise ValueError(f"vehicle parameters are for {values.shape[0]} agents, the state has {count}")
    return np.broadcast_to(values, (count, *values.shape[1:]))


def limit_tilt(thrust_acceleration: np.ndarray, max_tilt_rad: float) -> np.ndarray:
    """Clamp a thrust acceleration a + g e3 (N, 3) [m/s^2; ENU] to a cone around world up.

    The vertical part is floored at MIN_VERTICAL_THRUST_M_S2, then the horizontal part is
    scaled down (direction kept) until the tilt is at most `max_tilt_rad`: altitude is
    kept in preference to lateral tracking.
    """
    vertical = np.maximum(thrust_acceleration[..., 2], MIN_VERTICAL_THRUST_M_S2)
    horizontal = thrust_acceleration[..., :2]
    horizontal_norm = np.linalg.norm(horizontal, axis=-1)
    allowed = vertical * math.tan(max_tilt_rad)
    scale = np.minimum(1.0, allowed / np.maximum(horizontal_norm, _EPS))
    return np.concatenate([horizontal * scale[..., None], vertical[..., None]], axis=-1)


def body_rates_from_jerk(
    rotation: np.ndarray, thrust_norm: np.ndarray, jerk: np.ndarray, yaw_rad: np.ndarray, yaw_rate: np.ndarray
) -> np.ndarray:
    """Feed-forward body rates [rad/s; FLU] (N, 3) of the flatness map (Mellinger & Kumar 2011).

    Differentiating the thrust vector c z_b gives j = c' z_b + c (q x_b - p y_b), so
    p = -j.y_b / c and q = j.x_b / c. Yaw follows from keeping y_b normal to the heading
    x_c = (cos psi, sin psi, 0) (the convention of `attitude_from_acceleration`):
    r = (p x_c.z_b + psi' y_b.y_c) / (x_c.x_b), with y_c = (-sin psi, cos psi, 0).

    Args:
        rotation: attitude from the flatness map (N, 3, 3), body->world.
        thrust_norm: |a + g e3| [m/s^2] (N,).
        jerk: derivative of the commanded acceleration [m/s^3; ENU] (N, 3).
        yaw_rad, yaw_rate: heading [rad] and its rate [rad/s] (N,).
    """
    x_b, y_b, z_b = rotation[..., 0], rotation[..., 1], rotation[..., 2]
    c = np.maximum(thrust_norm, _EPS)
    p = -np.sum(jerk * y_b, axis=-1) / c
    q = np.sum(jerk * x_b, axis=-1) / c
    zeros = np.zeros_like(yaw_rad)
    x_c = np.stack([np.cos(yaw_rad), np.sin(yaw_rad), zeros], axis=-1)
    y_c = np.stack([-np.sin(yaw_rad), np.cos(yaw_rad), zeros], axis=-1)
    heading_alignment = np.sum(x_c * x_b, axis=-1)
    safe = np.where(np.abs(heading_alignment) > _EPS, heading_alignment, 1.0)
    r = (p * np.sum(x_c * z_b, axis=-1) + yaw_rate * np.sum(y_b * y_c, axis=-1)) / safe
    return np.stack([p, q, np.where(np.abs(heading_alignment) > _EPS, r, 0.0)], axis=-1)


def attitude_target_from_acceleration(
    acceleration: np.ndarray,
    reference: TrajectorySample,
    params: VehicleParams,
    *,
    max_tilt_rad: float,
    jerk: np.ndarray | None = None,
) -> AttitudeTarget:
    """Acceleration setpoint -> collective thrust, attitude and body-rate feed-forward (DESIGN §3).

    The thrust points along a + g e3 (tilt-limited), the heading comes from the reference
    yaw (`attitude_from_acceleration`), thrust = m |a + g e3| clipped to what the rotors
    can give.

    Args:
        acceleration: setpoint [m/s^2; ENU] (N, 3).
        reference: broadcast reference (its yaw and yaw rate are used), arrays (N, ...).
        params: vehicles, (1,) or (N,) rows.
        max_tilt_rad: tilt limit [rad].
        jerk: derivative of the setpoint [m/s^3] (N, 3) for body-rate feed-forward; None
            sends zero feed-forward rates.
    """
    count = acceleration.shape[0]
    thrust_acceleration = limit_tilt(acceleration + GRAVITY_M_S2 * E3, max_tilt_rad)
    limited = thrust_acceleration - GRAVITY_M_S2 * E3
    thrust_norm, rotation = attitude_from_acceleration(limited, reference.yaw)
    mass = per_agent(params.mass, count)
    thrust = np.clip(mass * thrust_norm, 0.0, per_agent(params.max_thrust, count))
    if jerk is None:
        rates = np.zeros((count, 3))
    else:
        rates = body_rates_from_jerk(rotation, thrust_norm, jerk, reference.yaw, reference.yaw_rate)
    return AttitudeTarget(thrust=thrust, quaternion=rotation_to_quat(rotation), body_rates=rates, acceleration=limited)
