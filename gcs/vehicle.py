"""Vehicle configuration (pydantic, at the file edge) and its array form for the cores.

A vehicle file in `configs/vehicles/` describes one quadrotor: mass, inertia, rotor
constants in the Gazebo/PX4 plugin convention of Gestelt (DESIGN §2), the rotor layout,
the gains of its PX4-like inner loop and the optional unmodelled effects (DESIGN §7),
which are all off in a nominal model. `VehicleParams` stacks one or many configs into
(N, ...) arrays so a heterogeneous swarm steps in one vectorized call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.config_files import load_yaml_model, resolve_config
from gcs.types import GRAVITY_M_S2

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Vector3 = tuple[float, float, float]
PositiveVector3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]
NonNegativeVector3 = tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat]

ROTOR_COUNT = 4
_LAYOUT_CENTROID_TOLERANCE_M = 1e-3


class StrictModel(BaseModel):
    """Base for config models: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class RotorConfig(StrictModel):
    """Rotor and motor constants, identical for the four rotors."""

    motor_constant: PositiveFloat
    """k_t: thrust per rotor f = k_t w^2 [N s^2/rad^2]."""
    moment_constant_m: PositiveFloat
    """k_m: reaction torque per rotor = k_m f [m] (Gestelt's momentConstant)."""
    rotor_drag_coefficient: NonNegativeFloat
    """k_drag: in-plane drag per rotor F = -k_drag w V_perp [N s^2/(m rad)]."""
    rolling_moment_coefficient: NonNegativeFloat
    """k_roll: rolling moment per rotor M = -k_roll w^2 V_perp [N s^3/(m rad^2)]."""
    max_rot_velocity_rad_s: PositiveFloat
    min_rot_velocity_rad_s: NonNegativeFloat = 0.0
    time_constant_up_s: PositiveFloat
    time_constant_down_s: PositiveFloat
    radius_m: PositiveFloat
    """Propeller radius [m] (ground effect, downwash, collision span)."""
    zero_thrust_airspeed_m_s: PositiveFloat = 25.0
    """alpha: axial inflow speed at which thrust reaches zero (Gazebo plugin)."""

    @model_validator(mode="after")
    def _speed_range(self) -> RotorConfig:
        if self.min_rot_velocity_rad_s >= self.max_rot_velocity_rad_s:
            raise ValueError("min_rot_velocity_rad_s must be below max_rot_velocity_rad_s")
        return self


class RotorPlacement(StrictModel):
    """One rotor of a custom layout, in the body FLU frame."""

    x_m: float
    y_m: float
    direction: Literal[1, -1]
    """+1: the reaction torque on the body is +z (rotor turns clockwise seen from above)."""


class LayoutConfig(StrictModel):
    """Rotor layout: `plus` and `x` from an arm length, `custom` from four placements.

    Rotor numbering follows Gestelt eq. 10 for `plus`: rotor 1 front (+x), 2 left (+y),
    3 back, 4 right, directions +1, -1, +1, -1. `x` is `plus` turned by 45 degrees
    (rotor 1 front-left, 2 back-left, 3 back-right, 4 front-right).
    """

    type: Literal["plus", "x", "custom"]
    arm_length_m: PositiveFloat | None = None
    rotors: list[RotorPlacement] | None = None

    @model_validator(mode="after")
    def _consistent(self) -> LayoutConfig:
        if self.type in ("plus", "x"):
            if self.arm_length_m is None:
                raise ValueError(f"layout {self.type!r} needs arm_length_m")
            if self.rotors is not None:
                raise ValueError(f"layout {self.type!r} takes arm_length_m, not rotors (use type: custom)")
            return self
        if self.arm_length_m is not None:
            raise ValueError("layout 'custom' takes rotors, not arm_length_m")
        if self.rotors is None:
            raise ValueError("layout 'custom' needs a list of rotors")
        if len(self.rotors) != ROTOR_COUNT:
            raise ValueError(f"layout has {len(self.rotors)} rotors; only quadrotors ({ROTOR_COUNT}) are supported")
        if sum(r.direction for r in self.rotors) != 0:
            raise ValueError("rotor directions must be two +1 and two -1, or yaw cannot be balanced")
        cx = sum(r.x_m for r in self.rotors) / ROTOR_COUNT
        cy = sum(r.y_m for r in self.rotors) / ROTOR_COUNT
        if math.hypot(cx, cy) > _LAYOUT_CENTROID_TOLERANCE_M:
            raise ValueError(
                f"rotor centroid is at ({cx:.4f}, {cy:.4f}) m, not at the centre of mass; "
                "hover would need unequal rotor speeds"
            )
        if any(math.hypot(r.x_m, r.y_m) < 1e-3 for r in self.rotors):
            raise ValueError("a rotor sits on the centre of mass; it cannot produce roll or pitch torque")
        return self

    def positions_and_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotor positions (4, 3) [m; FLU] and reaction-torque directions (4,)."""
        if self.type == "custom":
            assert self.rotors is not None  # guaranteed by the validator
            positions = np.array([[r.x_m, r.y_m, 0.0] for r in self.rotors])
            directions = np.array([float(r.direction) for r in self.rotors])
            return positions, directions
        assert self.arm_length_m is not None
        offset = 0.0 if self.type == "plus" else math.pi / 4.0
        angles = offset + np.arange(ROTOR_COUNT) * (math.pi / 2.0)
        positions = np.stack(
            [self.arm_length_m * np.cos(angles), self.arm_length_m * np.sin(angles), np.zeros(4)], axis=1
        )
        return positions, np.array([1.0, -1.0, 1.0, -1.0])


class InnerLoopConfig(StrictModel):
    """PX4-like inner loop: attitude P -> body-rate PID -> mixer, gains in SI (angular acceleration)."""

    attitude_p: PositiveVector3 = (8.0, 8.0, 4.0)
    """Attitude error [rad] -> body-rate setpoint [rad/s] gain [1/s] (roll, pitch, yaw)."""
    rate_p: PositiveVector3 = (60.0, 60.0, 30.0)
    """Body-rate error [rad/s] -> angular acceleration [rad/s^2] gain [1/s]."""
    rate_i: NonNegativeVector3 = (40.0, 40.0, 10.0)
    rate_d: NonNegativeVector3 = (0.5, 0.5, 0.0)
    rate_integral_limit_rad_s2: PositiveFloat = 30.0
    max_rates_rad_s: PositiveVector3 = (12.0, 12.0, 4.0)
    max_tilt_rad: Annotated[float, Field(gt=0.0, lt=math.pi / 2)] = math.radians(70.0)
    min_thrust_fraction: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.05
    """Collective thrust floor as a fraction of the maximum (keeps attitude control authority)."""


class RotorDragEffect(StrictModel):
    """Linear drag in the body frame: a = -R diag(dx, dy, dz) R^T v [1/s]."""

    dx: NonNegativeFloat
    dy: NonNegativeFloat
    dz: NonNegativeFloat = 0.0


class QuadraticDragEffect(StrictModel):
    """Parasitic drag a = -c |v| v [1/m]."""

    c: NonNegativeFloat


class ThrustScaleEffect(StrictModel):
    """Applied thrust = k x commanded (also covers a mass error)."""

    k: PositiveFloat


class MotorLagEffect(StrictModel):
    """Extra first-order lag of time constant tau [s] on the collective thrust."""

    tau: PositiveFloat


class LatencyEffect(StrictModel):
    """Pure delay [s] on the commands reaching the inner loop."""

    delay: PositiveFloat


class GroundEffect(StrictModel):
    """Cheeseman-Bennett: thrust x 1 / (1 - (r / (4 z))^2), z the height above ground."""

    rotor_radius: PositiveFloat


class WindEffect(StrictModel):
    """Constant disturbance acceleration [m/s^2; ENU] and wind velocity [m/s; ENU].

    The acceleration acts directly; the velocity enters the rotor-drag terms as relative air.
    """

    ax: float = 0.0
    ay: float = 0.0
    az: float = 0.0
    velocity_m_s: Vector3 = (0.0, 0.0, 0.0)


class BatterySagEffect(StrictModel):
    """Thrust x (1 - rate t), t from the start of the flight [1/s]."""

    rate: NonNegativeFloat


class DownwashEffect(StrictModel):
    """Downward push on an agent flying below another one.

    The upper agent's wake adds an acceleration -peak_acceleration * exp(-(r/width)^2)
    * exp(-dz/decay_length) (along -z) to an agent dz below it at lateral distance r.
    """

    peak_acceleration_m_s2: NonNegativeFloat
    width_m: PositiveFloat
    decay_length_m: PositiveFloat


class EffectsConfig(StrictModel):
    """Unmodelled effects (DESIGN §7); each is off when absent. Names match the gap tool's."""

    rotor_drag: RotorDragEffect | None = None
    quadratic_drag: QuadraticDragEffect | None = None
    thrust_scale: ThrustScaleEffect | None = None
    motor_lag: MotorLagEffect | None = None
    latency: LatencyEffect | None = None
    ground_effect: GroundEffect | None = None
    wind: WindEffect | None = None
    battery_sag: BatterySagEffect | None = None
    downwash: DownwashEffect | None = None

    def active(self) -> list[str]:
        return [name for name in type(self).model_fields if getattr(self, name) is not None]


class VehicleConfig(StrictModel):
    """One quadrotor model, as read from `configs/vehicles/<name>.yaml`."""

    name: str
    description: str = ""
    source: str = ""
    mass_kg: PositiveFloat
    inertia_kg_m2: PositiveVector3
    """Principal moments (Ixx, Iyy, Izz) [kg m^2] in FLU."""
    rotor_count: int = ROTOR_COUNT
    rotor: RotorConfig
    layout: LayoutConfig
    collision_radius_m: PositiveFloat
    """Radius of the sphere that must stay clear of obstacles [m]."""
    inner_loop: InnerLoopConfig = InnerLoopConfig()
    effects: EffectsConfig = EffectsConfig()
    assumed: list[str] = Field(default_factory=list)
    """Dotted paths of values that are assumptions rather than published figures."""

    @model_validator(mode="after")
    def _consistent(self) -> VehicleConfig:
        if self.rotor_count != ROTOR_COUNT:
            raise ValueError(f"rotor_count is {self.rotor_count}; only quadrotors ({ROTOR_COUNT}) are supported")
        ixx, iyy, izz = self.inertia_kg_m2
        if izz > ixx + iyy or ixx > iyy + izz or iyy > ixx + izz:
            raise ValueError("inertia_kg_m2 violates the triangle inequality; no rigid body has it")
        max_thrust = ROTOR_COUNT * self.rotor.motor_constant * self.rotor.max_rot_velocity_rad_s**2
        weight = self.mass_kg * GRAVITY_M_S2
        if max_thrust <= weight:
            raise ValueError(
                f"maximum thrust {max_thrust:.3f} N does not exceed the weight {weight:.3f} N; it cannot hover"
            )
        for dotted in self.assumed:
            _check_field_path(self, dotted)
        return self

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        """sqrt(m g / (4 k_t))."""
        return math.sqrt(self.mass_kg * GRAVITY_M_S2 / (ROTOR_COUNT * self.rotor.motor_constant))

    @property
    def max_thrust_n(self) -> float:
        return ROTOR_COUNT * self.rotor.motor_constant * self.rotor.max_rot_velocity_rad_s**2

    def with_effects(self, effects: EffectsConfig) -> VehicleConfig:
        return self.model_copy(update={"effects": effects})


def _check_field_path(model: BaseModel, dotted: str) -> None:
    node: object = model
    for part in dotted.split("."):
        fields = type(node).model_fields if isinstance(node, BaseModel) else {}
        if part not in fields:
            raise ValueError(f"assumed lists {dotted!r}, which is not a field of the vehicle config")
        node = getattr(node, part)


def load_vehicle(name_or_path: str | Path) -> VehicleConfig:
    """Load a vehicle config by name (`nuswarm`) or path; errors name the file, field and reason."""
    return load_yaml_model(VehicleConfig, resolve_config("vehicles", name_or_path))


def allocation_matrix(positions: np.ndarray, directions: np.ndarray, moment_constant_m: float) -> np.ndarray:
    """A (4, 4) with [f, tau_x, tau_y, tau_z] = A @ rotor_thrusts (Gestelt eq. 10, generalised).

    A rotor at (x, y) in FLU with thrust f along +z gives tau_x = y f, tau_y = -x f, and a
    reaction torque tau_z = direction * k_m * f.
    """
    return np.stack([np.ones(4), positions[:, 1], -positions[:, 0], directions * moment_constant_m])


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Physical parameters of N vehicles as arrays (one row per agent).

    Shapes: scalars (N,), inertia (N, 3), rotor_positions (N, 4, 3) [m; FLU],
    rotor_directions (N, 4), allocation and its inverse (N, 4, 4).
    """

    mass: np.ndarray
    inertia: np.ndarray
    motor_constant: np.ndarray
    moment_constant: np.ndarray
    rotor_drag_coefficient: np.ndarray
    rolling_moment_coefficient: np.ndarray
    min_rotor_speed: np.ndarray
    max_rotor_speed: np.ndarray
    time_constant_up: np.ndarray
    time_constant_down: np.ndarray
    rotor_radius: np.ndarray
    zero_thrust_airspeed: np.ndarray
    rotor_positions: np.ndarray
    rotor_directions: np.ndarray
    allocation: np.ndarray
    allocation_inverse: np.ndarray

    @property
    def count(self) -> int:
        return int(self.mass.shape[0])

    @property
    def hover_rotor_speed(self) -> np.ndarray:
        return np.sqrt(self.mass * GRAVITY_M_S2 / (ROTOR_COUNT * self.motor_constant))

    @property
    def max_thrust(self) -> np.ndarray:
        return ROTOR_COUNT * self.motor_constant * self.max_rotor_speed**2

    @staticmethod
    def from_configs(configs: Sequence[VehicleConfig]) -> VehicleParams:
        """Stack configs, one per agent, into arrays."""
        if not configs:
            raise ValueError("need at least one vehicle config")
        layouts = [c.layout.positions_and_directions() for c in configs]
        allocation = np.stack(
            [allocation_matrix(p, d, c.rotor.moment_constant_m) for (p, d), c in zip(layouts, configs, strict=True)]
        )

        def column(get: Callable[[VehicleConfig], float]) -> np.ndarray:
            return np.array([get(c) for c in configs], dtype=float)

        return VehicleParams(
            mass=column(lambda c: c.mass_kg),
            inertia=np.array([c.inertia_kg_m2 for c in configs], dtype=float),
            motor_constant=column(lambda c: c.rotor.motor_constant),
            moment_constant=column(lambda c: c.rotor.moment_constant_m),
            rotor_drag_coefficient=column(lambda c: c.rotor.rotor_drag_coefficient),
            rolling_moment_coefficient=column(lambda c: c.rotor.rolling_moment_coefficient),
            min_rotor_speed=column(lambda c: c.rotor.min_rot_velocity_rad_s),
            max_rotor_speed=column(lambda c: c.rotor.max_rot_velocity_rad_s),
            time_constant_up=column(lambda c: c.rotor.time_constant_up_s),
            time_constant_down=column(lambda c: c.rotor.time_constant_down_s),
            rotor_radius=column(lambda c: c.rotor.radius_m),
            zero_thrust_airspeed=column(lambda c: c.rotor.zero_thrust_airspeed_m_s),
            rotor_positions=np.stack([p for p, _ in layouts]),
            rotor_directions=np.stack([d for _, d in layouts]),
            allocation=allocation,
            allocation_inverse=np.linalg.inv(allocation),
        )

    @staticmethod
    def repeat(config: VehicleConfig, count: int) -> VehicleParams:
        """N identical vehicles."""
        return VehicleParams.from_configs([config] * count)
