"""The effect library (DESIGN §7): each unmodelled effect as a parametric model of the residual.

An effect contributes in one of two ways (both may apply to one effect):
- *linear* coefficients multiplying regressor columns, fitted by (bounded) least squares:
  thrust_scale (k - 1), battery_sag (rate), rotor_drag (dx, dy, dz), quadratic_drag (c),
  wind (ax, ay, az), downwash (peak acceleration);
- *searched* scalar parameters that change the nominal prediction itself, fitted by a 1-D
  grid search with bounded refinement: latency (delay), motor_lag (tau),
  ground_effect (rotor_radius), downwash (width, decay length).

Model (all in the world frame, per sample, shapes (T, 3)):
    T_eff = lag_tau(delay_d(T_nominal))                     thrust timing
    u     = R e3 * T_eff * G(z; r) / m                      G = 1 / (1 - (r / 4z)^2) (Cheeseman-Bennett)
    a     = u * (k - rate t) - g e3 - R diag(d) R^T v - c |v| v + w + downwash - R diag(d_nom) R^T v
Regressor names, parameter names and units match `gcs.vehicle.EffectsConfig` and the JSON output.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.sim2real.data import FlightData, nominal_drag_acceleration
from gcs.sim2real.signals import first_order_lag, fractional_delay
from gcs.types import GRAVITY_M_S2

GROUND_FACTOR_LIMIT = 2.0
"""The ground-effect factor is capped here (as the simulator does): the formula diverges at z = r / 4."""


@dataclass(frozen=True)
class Effect:
    """One effect: its linear coefficients (with lower bounds) and searched parameters (with grids).

    Attributes:
        name: effect name as in the JSON and the vehicle config.
        linear: names of the linear coefficients.
        lower_bounds: lower bound per linear coefficient (-inf, or 0 for drags and rates).
        searched: names of searched parameters, each with a grid (values include the null value).
        key: the parameter whose recovery the validation reports.
    """

    name: str
    linear: tuple[str, ...] = ()
    lower_bounds: tuple[float, ...] = ()
    searched: dict[str, np.ndarray] = field(default_factory=dict)
    key: str = ""

    @property
    def parameter_count(self) -> int:
        return len(self.linear) + len(self.searched)


EFFECTS: dict[str, Effect] = {
    e.name: e
    for e in (
        Effect("rotor_drag", ("dx", "dy", "dz"), (0.0, 0.0, 0.0), key="dx"),
        Effect("quadratic_drag", ("c",), (0.0,), key="c"),
        Effect("thrust_scale", ("k",), (-np.inf,), key="k"),
        Effect("motor_lag", searched={"tau": np.linspace(0.0, 0.25, 26)}, key="tau"),
        Effect("latency", searched={"delay": np.linspace(0.0, 0.25, 26)}, key="delay"),
        Effect("ground_effect", searched={"rotor_radius": np.linspace(0.0, 0.4, 21)}, key="rotor_radius"),
        Effect("wind", ("ax", "ay", "az"), (-np.inf,) * 3, key="az"),
        Effect("battery_sag", ("rate",), (0.0,), key="rate"),
        Effect(
            "downwash",
            ("peak_acceleration_m_s2",),
            (0.0,),
            searched={"width_m": np.geomspace(0.05, 1.0, 9), "decay_length_m": np.geomspace(0.1, 4.0, 9)},
            key="peak_acceleration_m_s2",
        ),
    )
}
"""Registry of effects, in the order of DESIGN §7."""

NULL_VALUES = {"k": 1.0}
"""Parameter values meaning "effect absent" where that is not 0."""


def thrust_timing(flight: FlightData, params: dict[str, float]) -> np.ndarray:
    """Nominal thrust [N] (T,) through the latency and extra motor lag in `params` (absent = 0)."""
    thrust = flight.thrust
    delay = params.get("latency.delay", 0.0)
    if delay > 0:
        thrust = fractional_delay(thrust, delay / flight.dt)
    tau = params.get("motor_lag.tau", 0.0)
    if tau > 0:
        thrust = first_order_lag(thrust, tau / flight.dt)
    return thrust


def ground_factor(height_m: np.ndarray, rotor_radius_m: float) -> np.ndarray:
    """Cheeseman-Bennett thrust factor 1 / (1 - (r / 4z)^2), capped at GROUND_FACTOR_LIMIT, (T,)."""
    if rotor_radius_m <= 0:
        return np.ones_like(height_m)
    ratio_squared = (rotor_radius_m / (4.0 * np.maximum(height_m, 1e-3))) ** 2
    return 1.0 / (1.0 - np.minimum(ratio_squared, 1.0 - 1.0 / GROUND_FACTOR_LIMIT))


def downwash_shape(flight: FlightData, width_m: float, decay_length_m: float) -> np.ndarray:
    """Sum over agents above of exp(-(r/width)^2) exp(-dz/decay), (T,); 0 without neighbours."""
    if flight.neighbours.shape[0] == 0:
        return np.zeros(flight.t.shape[0])
    offset = flight.neighbours - flight.position[None]  # (K, T, 3), neighbour minus self
    above = offset[..., 2]
    lateral_sq = offset[..., 0] ** 2 + offset[..., 1] ** 2
    shape = np.exp(-lateral_sq / width_m**2) * np.exp(-np.maximum(above, 0.0) / decay_length_m)
    return np.sum(np.where(above > 0, shape, 0.0), axis=0)


def thrust_direction_acceleration(flight: FlightData, params: dict[str, float]) -> np.ndarray:
    """u = R e3 T_eff G(z) / m [m/s^2], (T, 3): the modelled thrust acceleration before scaling."""
    thrust = thrust_timing(flight, params) * flight.inflow_factor
    thrust = thrust * ground_factor(flight.height, params.get("ground_effect.rotor_radius", 0.0))
    return flight.rotation[:, :, 2] * (thrust / flight.mass)[:, None]


def nominal_base(flight: FlightData, u: np.ndarray) -> np.ndarray:
    """u - g e3 minus the vehicle's own nominal rotor drag, (T, 3)."""
    base = u.copy()
    base[:, 2] -= GRAVITY_M_S2
    if np.any(flight.nominal_drag_1_s > 0):
        base += nominal_drag_acceleration(flight.rotation, flight.velocity, flight.nominal_drag_1_s)
    return base


def static_columns(flight: FlightData, name: str) -> np.ndarray | None:
    """Regressor columns (T, 3, p) of an effect that depend on no searched parameter, else None."""
    if name == "rotor_drag":
        body_velocity = np.einsum("tji,tj->ti", flight.rotation, flight.velocity)  # R^T v
        return -flight.rotation * body_velocity[:, None, :]  # column i: -R e_i (R^T v)_i
    if name == "quadratic_drag":
        speed = np.linalg.norm(flight.velocity, axis=1, keepdims=True)
        return (-speed * flight.velocity)[:, :, None]
    if name == "wind":
        return np.broadcast_to(np.eye(3), (flight.t.shape[0], 3, 3))
    return None


def dynamic_columns(flight: FlightData, name: str, u: np.ndarray, params: dict[str, float]) -> np.ndarray:
    """Regressor columns (T, 3, p) that depend on the thrust model u (T, 3) or on searched parameters."""
    if name == "thrust_scale":
        return u[:, :, None]
    if name == "battery_sag":
        return (-flight.t[:, None] * u)[:, :, None]
    if name == "downwash":
        shape = downwash_shape(flight, params["downwash.width_m"], params["downwash.decay_length_m"])
        columns = np.zeros((flight.t.shape[0], 3, 1))
        columns[:, 2, 0] = -shape
        return columns
    raise KeyError(name)


def model_acceleration(flight: FlightData, params: dict[str, float]) -> np.ndarray:
    """Full-rate model acceleration [m/s^2; ENU] (T, 3) for fitted parameters (keys 'effect.param')."""
    u = thrust_direction_acceleration(flight, params)
    a = nominal_base(flight, u)
    names = {key.split(".")[0] for key in params}
    for name in names:
        effect = EFFECTS[name]
        if not effect.linear:
            continue
        columns = static_columns(flight, name)
        if columns is None:
            columns = dynamic_columns(flight, name, u, params)
        coefficients = np.array([linear_coefficient(name, c, params[f"{name}.{c}"]) for c in effect.linear])
        a = a + columns @ coefficients
    return a


def linear_coefficient(effect: str, parameter: str, value: float) -> float:
    """Regressor coefficient for a reported parameter value (k is reported as k, fitted as k - 1)."""
    return value - 1.0 if (effect, parameter) == ("thrust_scale", "k") else value


def reported_value(effect: str, parameter: str, coefficient: float) -> float:
    return coefficient + 1.0 if (effect, parameter) == ("thrust_scale", "k") else coefficient
