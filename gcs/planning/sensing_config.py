"""Configuration of the simulated range sensor and log-odds maps of `pipeline` with `map: sensed`."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field

from gcs.planning.config import ConfigPart, NonNegativeFloat, PositiveFloat
from gcs.virtual_world.sensor import RangeSensor

RayCount = Annotated[int, Field(ge=1, le=4096)]
FieldOfViewDeg = Annotated[float, Field(gt=0.0, le=360.0, allow_inf_nan=False)]


class SensingConfig(ConfigPart):
    """Each agent's range sensor (held level, turned by the agent's yaw) and the update of its map.

    A lidar spreads `horizontal_rays` azimuths over `horizontal_fov_deg` (360: a full turn) and
    `vertical_rays` elevations over `vertical_fov_deg`; a depth camera looks along the heading with
    `horizontal_rays` x `vertical_rays` pixels (fields of view below 180 degrees).
    """

    sensor: Literal["lidar", "depth_camera"] = "lidar"
    horizontal_rays: RayCount = 90
    vertical_rays: RayCount = 12
    horizontal_fov_deg: FieldOfViewDeg = 360.0
    vertical_fov_deg: FieldOfViewDeg = 60.0
    max_range_m: PositiveFloat = 5.0
    range_noise_std_m: NonNegativeFloat = 0.0
    """Gaussian noise of the hit ranges [m] (drawn from the planner's seeded generator)."""

    def range_sensor(self) -> RangeSensor:
        """The sensor's ray layout; ValueError for a depth camera with a field of view of 180 degrees or more."""
        layout = RangeSensor.lidar if self.sensor == "lidar" else RangeSensor.depth_camera
        return layout(
            self.horizontal_rays, self.vertical_rays,
            horizontal_fov_rad=math.radians(self.horizontal_fov_deg),
            vertical_fov_rad=math.radians(self.vertical_fov_deg), max_range_m=self.max_range_m,
        )  # fmt: skip
