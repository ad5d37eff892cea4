"""Bench fits -> a `VehicleConfig`, and its YAML with the fit quality as comments.

The fitted constants replace those of a base config (everything else, e.g. layout, drag and
inner-loop gains, is kept); without a base, a minimal config is assembled from the few
geometric values given and the rest is listed in `assumed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from gcs.config_files import ConfigError, load_yaml_model, validate_mapping
from gcs.identification.bench import BenchFit
from gcs.vehicle import VehicleConfig

DEFAULT_TIME_CONSTANT_UP_S = 0.0125
"""Used without a base config or step tests (the Crazyflie value, DESIGN §2)."""
DEFAULT_TIME_CONSTANT_DOWN_S = 0.025
COLLISION_MARGIN_M = 0.02
"""Added to arm length + propeller radius for the collision sphere without a base config [m]."""


@dataclass(frozen=True)
class Geometry:
    """What a config needs beyond the bench when there is no base: arm length, propeller radius [m], layout."""

    arm_length_m: float | None = None
    rotor_radius_m: float | None = None
    layout: str = "x"


def build_vehicle(
    fit: BenchFit,
    *,
    name: str,
    base: VehicleConfig | None = None,
    mass_kg: float | None = None,
    inertia_kg_m2: tuple[float, float, float] | None = None,
    geometry: Geometry | None = None,
    source: str = "",
) -> VehicleConfig:
    """The vehicle config with the fitted rotor constants (validated like any config file)."""
    measured = {"rotor.motor_constant", "rotor.moment_constant_m"}
    rotor: dict[str, Any] = {"motor_constant": fit.motor_constant.value,
                             "moment_constant_m": fit.moment_constant.value}
    if fit.current is not None:
        rotor["max_rot_velocity_rad_s"] = fit.current.max_speed_rad_s
        measured.add("rotor.max_rot_velocity_rad_s")
    if fit.steps is not None:
        for key, value in (("time_constant_up_s", fit.steps.tau_up_s), ("time_constant_down_s", fit.steps.tau_down_s)):
            if value is not None:
                rotor[key] = value
                measured.add(f"rotor.{key}")
    if mass_kg is not None:
        measured.add("mass_kg")
    if inertia_kg_m2 is not None:
        measured.add("inertia_kg_m2")
    if base is not None:
        data = base.model_dump(mode="json")
        data["rotor"].update(rotor)
        assumed = [a for a in data.get("assumed", []) if a not in measured]
    else:
        data, assumed = _from_scratch(fit, rotor, mass_kg, inertia_kg_m2, geometry or Geometry())
    data["name"] = name
    if mass_kg is not None:
        data["mass_kg"] = mass_kg
    if inertia_kg_m2 is not None:
        data["inertia_kg_m2"] = list(inertia_kg_m2)
    data["assumed"] = assumed
    data["source"] = source or f"bench fit of {fit.source}" + (f" on base {base.name}" if base else "")
    return validate_mapping(VehicleConfig, data, f"vehicle {name!r} built from {fit.source}")


def _from_scratch(
    fit: BenchFit,
    rotor: dict[str, Any],
    mass_kg: float | None,
    inertia_kg_m2: tuple[float, float, float] | None,
    geometry: Geometry,
) -> tuple[dict[str, Any], list[str]]:
    missing = [flag for flag, value in (("--mass", mass_kg), ("--inertia or --inertia-file", inertia_kg_m2),
                                        ("--arm-length", geometry.arm_length_m),
                                        ("--rotor-radius", geometry.rotor_radius_m)) if value is None]
    if missing:
        raise ConfigError(f"without --base the vehicle needs {', '.join(missing)}")
    assert geometry.arm_length_m is not None and geometry.rotor_radius_m is not None
    assumed = ["rotor.rotor_drag_coefficient", "rotor.rolling_moment_coefficient", "collision_radius_m", "inner_loop"]
    rotor = {"rotor_drag_coefficient": 0.0, "rolling_moment_coefficient": 0.0, "radius_m": geometry.rotor_radius_m,
             **rotor}
    if "max_rot_velocity_rad_s" not in rotor:
        rotor["max_rot_velocity_rad_s"] = fit.max_measured_speed_rad_s
        assumed.append("rotor.max_rot_velocity_rad_s")
    for key, default in (("time_constant_up_s", DEFAULT_TIME_CONSTANT_UP_S),
                         ("time_constant_down_s", DEFAULT_TIME_CONSTANT_DOWN_S)):
        if key not in rotor:
            rotor[key] = default
            assumed.append(f"rotor.{key}")
    data = {
        "description": "built by `gcs vehicle from-bench`",
        "mass_kg": mass_kg,
        "inertia_kg_m2": list(inertia_kg_m2 or ()),
        "rotor": rotor,
        "layout": {"type": geometry.layout, "arm_length_m": geometry.arm_length_m},
        "collision_radius_m": math.ceil(100 * (geometry.arm_length_m + geometry.rotor_radius_m + COLLISION_MARGIN_M))
        / 100,
    }
    return data, assumed


def vehicle_yaml(vehicle: VehicleConfig, comment_lines: list[str]) -> str:
    """The config as YAML, preceded by `comment_lines` as `#` comments."""
    header = "".join(f"# {line}\n" for line in comment_lines)
    return header + yaml.safe_dump(vehicle.model_dump(mode="json", exclude_defaults=False), sort_keys=False)


def write_vehicle(path: str | Path, vehicle: VehicleConfig, comment_lines: list[str]) -> VehicleConfig:
    """Write the YAML and load it back (the file must be a valid vehicle config); returns what was loaded."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(vehicle_yaml(vehicle, comment_lines))
    loaded = load_yaml_model(VehicleConfig, path)
    if loaded != vehicle:
        raise ConfigError(f"{path}: the written config does not load back to the same values")
    return loaded
