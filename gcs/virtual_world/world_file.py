"""World files (`configs/worlds/*.yaml`): pydantic schema at the file edge, built into a `World`.

A file lists explicit obstacles and/or generators (the seeded pillar forest), the map
bounds, an optional geofence (box or x-y polygon with heights; the bounds by default) and
optional start and goal regions. Errors name the file, the field and the reason
(`gcs.config_files.ConfigError`). All lengths in metres, angles in degrees, ENU world frame.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.config_files import ConfigError, available_configs, load_yaml_model, resolve_config
from gcs.virtual_world.generators import generate_forest
from gcs.virtual_world.geofence import AxisAlignedBox, Geofence
from gcs.virtual_world.primitives import Boxes, Cylinders, Spheres
from gcs.virtual_world.world import World

WORLD_CONFIG_KIND = "worlds"

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
XY = tuple[Finite, Finite]
XYZ = tuple[Finite, Finite, Finite]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _range(value: float | tuple[float, float], name: str) -> tuple[float, float]:
    low, high = (value, value) if isinstance(value, int | float) else value
    if low > high:
        raise ValueError(f"{name} range [{low}, {high}] has low above high")
    return float(low), float(high)


class RegionSpec(_Strict):
    """Axis-aligned box between two corners [m]."""

    min_m: XYZ
    max_m: XYZ

    @model_validator(mode="after")
    def _ordered(self) -> RegionSpec:
        if any(h <= lo for lo, h in zip(self.min_m, self.max_m, strict=True)):
            raise ValueError(f"max_m {list(self.max_m)} must be above min_m {list(self.min_m)} on every axis")
        return self

    def build(self) -> AxisAlignedBox:
        return AxisAlignedBox(np.array(self.min_m), np.array(self.max_m))


class AreaSpec(_Strict):
    """Axis-aligned rectangle in the x-y plane [m]."""

    min_m: XY
    max_m: XY

    @model_validator(mode="after")
    def _ordered(self) -> AreaSpec:
        if any(h <= lo for lo, h in zip(self.min_m, self.max_m, strict=True)):
            raise ValueError(f"max_m {list(self.max_m)} must be above min_m {list(self.min_m)} in x and y")
        return self


class CircleSpec(_Strict):
    """Disc in the x-y plane: centre [m] and radius [m]."""

    center_m: XY
    radius_m: Positive


class CylinderSpec(_Strict):
    """Vertical pillar: axis (x, y) [m], radius [m], bottom and top heights [m]."""

    type: Literal["cylinder"]
    center_m: XY
    radius_m: Positive
    z_min_m: Finite = 0.0
    z_max_m: Finite

    @model_validator(mode="after")
    def _heights(self) -> CylinderSpec:
        if self.z_max_m <= self.z_min_m:
            raise ValueError(f"z_max_m {self.z_max_m} must be above z_min_m {self.z_min_m}")
        return self


class BoxSpec(_Strict):
    """Box: centre [m], edge lengths along its own axes [m], turned by yaw_deg about z [deg, CCW]."""

    type: Literal["box"]
    center_m: XYZ
    size_m: tuple[Positive, Positive, Positive]
    yaw_deg: Finite = 0.0


class SphereSpec(_Strict):
    """Sphere: centre [m] and radius [m]."""

    type: Literal["sphere"]
    center_m: XYZ
    radius_m: Positive


ObstacleSpec = Annotated[CylinderSpec | BoxSpec | SphereSpec, Field(discriminator="type")]


class ForestSpec(_Strict):
    """Seeded random pillar forest (see `generate_forest`)."""

    generator: Literal["forest"]
    seed: int
    area: AreaSpec
    count: Annotated[int, Field(ge=0)] | None = None
    density_per_m2: NonNegative | None = None
    """Pillars per square metre of `area`; give this or `count`."""
    radius_m: Positive | tuple[Positive, Positive]
    height_m: Positive | tuple[Positive, Positive]
    z_min_m: Finite = 0.0
    min_gap_m: NonNegative
    """Free space between the surfaces of any two pillars [m]."""
    keep_out: list[CircleSpec | AreaSpec] = Field(default_factory=list)
    clear_of_regions_m: NonNegative | None = None
    """Keep pillars this far from the world's start and goal regions [m]; omit to allow them there."""
    max_attempts: Annotated[int, Field(gt=0)] = 20_000

    @model_validator(mode="after")
    def _consistent(self) -> ForestSpec:
        if (self.count is None) == (self.density_per_m2 is None):
            raise ValueError("give exactly one of count and density_per_m2")
        _range(self.radius_m, "radius_m")
        _range(self.height_m, "height_m")
        return self

    @property
    def pillar_count(self) -> int:
        if self.count is not None:
            return self.count
        assert self.density_per_m2 is not None  # guaranteed by the validator
        (x0, y0), (x1, y1) = self.area.min_m, self.area.max_m
        return round(self.density_per_m2 * (x1 - x0) * (y1 - y0))


class BoxGeofenceSpec(_Strict):
    type: Literal["box"]
    min_m: XYZ
    max_m: XYZ


class PolygonGeofenceSpec(_Strict):
    """x-y polygon, vertices in order around the boundary [m], extruded from z_min_m to z_max_m [m]."""

    type: Literal["polygon"]
    vertices_m: list[XY]
    z_min_m: Finite
    z_max_m: Finite


GeofenceSpec = Annotated[BoxGeofenceSpec | PolygonGeofenceSpec, Field(discriminator="type")]


class WorldFile(_Strict):
    """One world, as read from `configs/worlds/<name>.yaml`."""

    name: str
    description: str = ""
    source: str = ""
    bounds: RegionSpec
    geofence: GeofenceSpec | None = None
    start_region: RegionSpec | None = None
    goal_region: RegionSpec | None = None
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    generators: list[ForestSpec] = Field(default_factory=list)

    @model_validator(mode="after")
    def _regions_inside(self) -> WorldFile:
        bounds = self.bounds.build()
        for label, region in (("start_region", self.start_region), ("goal_region", self.goal_region)):
            if region is not None and not bounds.contains_box(region.build()):
                raise ValueError(f"{label} must lie inside bounds")
        return self


def _geofence(spec: GeofenceSpec | None, bounds: AxisAlignedBox) -> Geofence:
    if spec is None:
        return Geofence.box(bounds.min_m, bounds.max_m)
    if isinstance(spec, BoxGeofenceSpec):
        return Geofence.box(spec.min_m, spec.max_m)
    return Geofence.polygon(np.array(spec.vertices_m, dtype=float), spec.z_min_m, spec.z_max_m)


def _forest(spec: ForestSpec, regions: list[AxisAlignedBox]) -> Cylinders:
    circles = np.array([[*k.center_m, k.radius_m] for k in spec.keep_out if isinstance(k, CircleSpec)])
    rectangles = [[*k.min_m, *k.max_m] for k in spec.keep_out if isinstance(k, AreaSpec)]
    if spec.clear_of_regions_m is not None:
        margin = spec.clear_of_regions_m
        rectangles += [[*(r.min_m[:2] - margin), *(r.max_m[:2] + margin)] for r in regions]
    return generate_forest(
        np.random.default_rng(spec.seed),
        area_min_xy_m=spec.area.min_m,
        area_max_xy_m=spec.area.max_m,
        count=spec.pillar_count,
        radius_range_m=_range(spec.radius_m, "radius_m"),
        height_range_m=_range(spec.height_m, "height_m"),
        min_gap_m=spec.min_gap_m,
        z_min_m=spec.z_min_m,
        keep_out_circles=circles,
        keep_out_rectangles=np.array(rectangles, dtype=float),
        max_attempts=spec.max_attempts,
    )


def build_world(spec: WorldFile, source: str = "world") -> World:
    """Turn a validated world file into a `World`; `source` names the file in errors.

    Raises:
        ConfigError: a generator cannot place its obstacles, or the parts do not fit together.
    """
    bounds = spec.bounds.build()
    start = spec.start_region.build() if spec.start_region else None
    goal = spec.goal_region.build() if spec.goal_region else None
    try:
        geofence = _geofence(spec.geofence, bounds)
    except ValueError as error:
        raise ConfigError(f"{source}: field 'geofence': {error}") from None
    cylinders = [s for s in spec.obstacles if isinstance(s, CylinderSpec)]
    boxes = [s for s in spec.obstacles if isinstance(s, BoxSpec)]
    spheres = [s for s in spec.obstacles if isinstance(s, SphereSpec)]
    pillar_sets = [
        Cylinders(
            np.array([c.center_m for c in cylinders]).reshape(-1, 2),
            np.array([c.radius_m for c in cylinders]),
            np.array([c.z_min_m for c in cylinders]),
            np.array([c.z_max_m for c in cylinders]),
        )
    ]
    regions = [r for r in (start, goal) if r is not None]
    for index, generator in enumerate(spec.generators):
        try:
            pillar_sets.append(_forest(generator, regions))
        except ValueError as error:
            raise ConfigError(f"{source}: field 'generators.{index}': {error}") from None
    try:
        return World(
            bounds=bounds,
            cylinders=Cylinders(
                np.concatenate([p.center_xy_m for p in pillar_sets]),
                np.concatenate([p.radius_m for p in pillar_sets]),
                np.concatenate([p.z_min_m for p in pillar_sets]),
                np.concatenate([p.z_max_m for p in pillar_sets]),
            ),
            boxes=Boxes(
                np.array([b.center_m for b in boxes]).reshape(-1, 3),
                0.5 * np.array([b.size_m for b in boxes]).reshape(-1, 3),
                np.array([math.radians(b.yaw_deg) for b in boxes]),
            ),
            spheres=Spheres(
                np.array([s.center_m for s in spheres]).reshape(-1, 3), np.array([s.radius_m for s in spheres])
            ),
            geofence=geofence,
            start_region=start,
            goal_region=goal,
            name=spec.name,
            description=spec.description,
        )
    except ValueError as error:
        raise ConfigError(f"{source}: {error}") from None


def load_world(name_or_path: str | Path) -> World:
    """Load a world by name (`forest`) or path; errors name the file, field and reason."""
    path = resolve_config(WORLD_CONFIG_KIND, name_or_path)
    return build_world(load_yaml_model(WorldFile, path), str(path))


def available_worlds() -> list[str]:
    """Names of the shipped worlds (`configs/worlds/*.yaml`)."""
    return available_configs(WORLD_CONFIG_KIND)
