"""Optional unmodelled effects (DESIGN §7) as per-agent parameter arrays and pure functions.

Each agent's `VehicleConfig.effects` may switch on a different set; `EffectParams` stacks
them into (N, ...) arrays whose neutral values (zeros, or ones for factors) make an absent
effect a no-op. Command latency and motor lag need memory, so the arrays live here but the
state (a delay line, a filter value) is kept by the `Simulator`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.sim_agents.drag import rotor_drag_acceleration
from gcs.vehicle import EffectsConfig, VehicleConfig

GROUND_EFFECT_MAX_FACTOR = 2.0
"""Upper clamp of the Cheeseman-Bennett thrust factor [-].

The formula diverges at z = r/4 and is only validated for z/r above about 0.5 (factor 4/3);
we let it grow to 2x (reached at z = r / (4 sqrt(1/2)) ~ 0.35 r) and hold it there down to
the ground, so a vehicle resting on the ground sees a finite, strong ground effect.
"""


@dataclass(frozen=True, slots=True)
class EffectParams:
    """Per-agent effect parameters, neutral where an effect is off.

    Attributes:
        wind_acceleration: constant disturbance [m/s^2; ENU], shape (N, 3).
        wind_velocity: air velocity [m/s; ENU] entering the rotor-drag terms, shape (N, 3).
        linear_drag: (dx, dy, dz) of a = -R diag(d) R^T v [1/s], shape (N, 3).
        quadratic_drag: c of a = -c |v| v [1/m], shape (N,).
        thrust_scale: k of applied = k x commanded thrust [-], shape (N,) (1 when off).
        battery_sag_rate: thrust x (1 - rate t) [1/s], shape (N,).
        ground_effect_radius: rotor radius of the ground-effect model [m], shape (N,) (0 when off).
        downwash_peak: peak downward acceleration [m/s^2], shape (N,) (0 when off).
        downwash_width: lateral width [m], shape (N,).
        downwash_decay: vertical decay length [m], shape (N,).
        latency: pure command delay [s], shape (N,).
        motor_lag: time constant of the extra collective-thrust lag [s], shape (N,) (0 when off).
    """

    wind_acceleration: np.ndarray
    wind_velocity: np.ndarray
    linear_drag: np.ndarray
    quadratic_drag: np.ndarray
    thrust_scale: np.ndarray
    battery_sag_rate: np.ndarray
    ground_effect_radius: np.ndarray
    downwash_peak: np.ndarray
    downwash_width: np.ndarray
    downwash_decay: np.ndarray
    latency: np.ndarray
    motor_lag: np.ndarray

    @property
    def count(self) -> int:
        return int(self.thrust_scale.shape[0])

    @property
    def has_wind(self) -> bool:
        return bool(np.any(self.wind_acceleration) or np.any(self.wind_velocity))

    @property
    def has_thrust_factor(self) -> bool:
        return bool(
            np.any(self.thrust_scale != 1.0) or np.any(self.battery_sag_rate) or np.any(self.ground_effect_radius)
        )

    @property
    def has_drag(self) -> bool:
        return bool(np.any(self.linear_drag) or np.any(self.quadratic_drag))

    @property
    def has_downwash(self) -> bool:
        return bool(np.any(self.downwash_peak))

    @staticmethod
    def neutral(count: int) -> EffectParams:
        """N agents with every effect off."""
        return EffectParams.from_effects([EffectsConfig()] * count)

    @staticmethod
    def from_configs(configs: Sequence[VehicleConfig], *, enabled: bool = True) -> EffectParams:
        """Effects of each vehicle config; all neutral when `enabled` is False."""
        if not enabled:
            return EffectParams.neutral(len(configs))
        return EffectParams.from_effects([c.effects for c in configs])

    @staticmethod
    def from_effects(effects: Sequence[EffectsConfig]) -> EffectParams:
        """Stack one `EffectsConfig` per agent."""
        n = len(effects)
        out = {
            "wind_acceleration": np.zeros((n, 3)),
            "wind_velocity": np.zeros((n, 3)),
            "linear_drag": np.zeros((n, 3)),
            "quadratic_drag": np.zeros(n),
            "thrust_scale": np.ones(n),
            "battery_sag_rate": np.zeros(n),
            "ground_effect_radius": np.zeros(n),
            "downwash_peak": np.zeros(n),
            "downwash_width": np.ones(n),
            "downwash_decay": np.ones(n),
            "latency": np.zeros(n),
            "motor_lag": np.zeros(n),
        }
        for i, e in enumerate(effects):
            if e.wind is not None:
                out["wind_acceleration"][i] = (e.wind.ax, e.wind.ay, e.wind.az)
                out["wind_velocity"][i] = e.wind.velocity_m_s
            if e.rotor_drag is not None:
                out["linear_drag"][i] = (e.rotor_drag.dx, e.rotor_drag.dy, e.rotor_drag.dz)
            if e.quadratic_drag is not None:
                out["quadratic_drag"][i] = e.quadratic_drag.c
            if e.thrust_scale is not None:
                out["thrust_scale"][i] = e.thrust_scale.k
            if e.battery_sag is not None:
                out["battery_sag_rate"][i] = e.battery_sag.rate
            if e.ground_effect is not None:
                out["ground_effect_radius"][i] = e.ground_effect.rotor_radius
            if e.downwash is not None:
                out["downwash_peak"][i] = e.downwash.peak_acceleration_m_s2
                out["downwash_width"][i] = e.downwash.width_m
                out["downwash_decay"][i] = e.downwash.decay_length_m
            if e.latency is not None:
                out["latency"][i] = e.latency.delay
            if e.motor_lag is not None:
                out["motor_lag"][i] = e.motor_lag.tau
        return EffectParams(**out)


def ground_effect_factor(height_m: np.ndarray, rotor_radius_m: np.ndarray) -> np.ndarray:
    """Cheeseman-Bennett thrust factor 1 / (1 - (r / (4 z))^2) (DESIGN §7), clamped to GROUND_EFFECT_MAX_FACTOR.

    Args:
        height_m: rotor height above the ground z [m], shape (N,).
        rotor_radius_m: r [m], shape (N,); 0 gives factor 1 (effect off).

    Returns:
        Thrust factor in [1, GROUND_EFFECT_MAX_FACTOR], shape (N,).
    """
    # (r/4z)^2 at which the factor reaches the clamp: 1 - 1/max.
    max_ratio_squared = 1.0 - 1.0 / GROUND_EFFECT_MAX_FACTOR
    ratio = rotor_radius_m / (4.0 * np.maximum(height_m, 1e-9))
    ratio_squared = np.minimum(ratio * ratio, max_ratio_squared)
    return 1.0 / (1.0 - ratio_squared)


def thrust_factor(height_m: np.ndarray, time_s: float, effects: EffectParams) -> np.ndarray:
    """Product of thrust scale, battery sag (1 - rate t, floored at 0) and ground effect, shape (N,)."""
    sag = np.maximum(1.0 - effects.battery_sag_rate * time_s, 0.0)
    return effects.thrust_scale * sag * ground_effect_factor(height_m, effects.ground_effect_radius)


def downwash_acceleration(position: np.ndarray, effects: EffectParams) -> np.ndarray:
    """Vertical acceleration [m/s^2] (<= 0) on each agent from the wakes of the agents above it, shape (N,).

    DownwashEffect model (gcs.vehicle): every agent j a height dz > 0 above agent i at lateral
    distance r adds -peak_i exp(-(r / width_i)^2) exp(-dz / decay_i), with agent i's parameters
    (the effect belongs to the agent that feels it). Pairwise over the agents that have it on.
    """
    out = np.zeros(position.shape[0])
    affected = np.flatnonzero(effects.downwash_peak)
    if affected.size == 0:
        return out
    below = position[affected]
    dx = position[None, :, 0] - below[:, None, 0]
    dy = position[None, :, 1] - below[:, None, 1]
    dz = position[None, :, 2] - below[:, None, 2]
    width = effects.downwash_width[affected, None]
    decay = effects.downwash_decay[affected, None]
    wake = np.exp(-(dx * dx + dy * dy) / (width * width) - np.maximum(dz, 0.0) / decay)
    wake = np.where(dz > 0.0, wake, 0.0)
    out[affected] = -effects.downwash_peak[affected] * wake.sum(axis=1)
    return out


def drag_acceleration(velocity: np.ndarray, rotation: np.ndarray, effects: EffectParams) -> np.ndarray:
    """Linear body-frame drag -R diag(d) R^T v plus quadratic drag -c |v| v (DESIGN §7) [m/s^2; ENU], shape (N, 3).

    Args:
        velocity: v [m/s; ENU], shape (N, 3).
        rotation: R body->world, shape (N, 3, 3).
        effects: the per-agent coefficients.
    """
    linear = rotor_drag_acceleration(rotation, effects.linear_drag, velocity)
    speed = np.sqrt(np.sum(velocity * velocity, axis=1))
    return linear - (effects.quadratic_drag * speed)[:, None] * velocity


def external_acceleration(
    position: np.ndarray, velocity: np.ndarray, rotation: np.ndarray, effects: EffectParams
) -> np.ndarray | None:
    """Sum of wind, drag and downwash accelerations [m/s^2; ENU], shape (N, 3); None when all are off."""
    total: np.ndarray | None = None
    if np.any(effects.wind_acceleration):
        total = effects.wind_acceleration.copy()
    if effects.has_drag:
        drag = drag_acceleration(velocity, rotation, effects)
        total = drag if total is None else total + drag
    if effects.has_downwash:
        push = np.zeros_like(velocity)
        push[:, 2] = downwash_acceleration(position, effects)
        total = push if total is None else total + push
    return total
