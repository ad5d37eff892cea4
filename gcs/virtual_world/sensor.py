"""Simulated range sensors: rays of a lidar or depth camera cast analytically against the World.

Every agent, virtual or physical, perceives the virtual obstacles through this sensor
(DESIGN §5). Rays are fixed in the body frame (FLU, sensor at the body origin) and turned into
the world frame (ENU) by each agent's attitude; one vectorized cast covers agents x rays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.geometry import quat_to_rotation
from gcs.virtual_world.world import World

LIDAR_VERTICAL_FOV_RAD = math.radians(30.0)
"""Default vertical field of view of the lidar [rad] (a 16-channel spinning lidar)."""
LIDAR_MAX_RANGE_M = 10.0
"""Default lidar range [m]."""
DEPTH_HORIZONTAL_FOV_RAD = math.radians(87.0)
"""Default depth-camera horizontal field of view [rad] (Intel RealSense D435 depth stream)."""
DEPTH_VERTICAL_FOV_RAD = math.radians(58.0)
"""Default depth-camera vertical field of view [rad] (RealSense D435)."""
DEPTH_MAX_RANGE_M = 5.0
"""Default depth-camera range [m]."""
_FULL_TURN_RAD = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class RangeSensor:
    """A fan of rays in the body frame, laid out as an image of rows x columns.

    Attributes:
        directions_body: unit ray directions [FLU body], shape (rows * columns, 3), row-major
            with the top row (highest elevation) first and columns left to right (for the lidar,
            increasing azimuth).
        rows: image height [rays].
        columns: image width [rays].
        max_range_m: longest measurable range [m]; farther hits are misses.
    """

    directions_body: np.ndarray
    rows: int
    columns: int
    max_range_m: float

    def __post_init__(self) -> None:
        directions = np.asarray(self.directions_body, dtype=float)
        if directions.shape != (self.rows * self.columns, 3):
            raise ValueError(f"directions_body must have shape ({self.rows * self.columns}, 3), got {directions.shape}")
        if not np.allclose(np.linalg.norm(directions, axis=1), 1.0):
            raise ValueError("directions_body must be unit vectors")
        if not (math.isfinite(self.max_range_m) and self.max_range_m > 0.0):
            raise ValueError(f"max_range_m must be > 0, got {self.max_range_m}")
        object.__setattr__(self, "directions_body", directions)

    @property
    def ray_count(self) -> int:
        return self.rows * self.columns

    @staticmethod
    def lidar(
        horizontal_rays: int = 360,
        vertical_rays: int = 16,
        *,
        horizontal_fov_rad: float = _FULL_TURN_RAD,
        vertical_fov_rad: float = LIDAR_VERTICAL_FOV_RAD,
        max_range_m: float = LIDAR_MAX_RANGE_M,
    ) -> RangeSensor:
        """Spinning-lidar rays: azimuths spread over the horizontal FOV (a full turn: -pi .. pi,
        end excluded, so azimuth 0 = body +x is a ray for even counts), elevations over the
        vertical FOV (one channel: elevation 0)."""
        if horizontal_rays < 1 or vertical_rays < 1:
            raise ValueError("a lidar needs at least one ray in each direction")
        if horizontal_fov_rad >= _FULL_TURN_RAD:
            azimuth = np.linspace(-math.pi, math.pi, horizontal_rays, endpoint=False)
        else:
            azimuth = np.linspace(-0.5 * horizontal_fov_rad, 0.5 * horizontal_fov_rad, horizontal_rays)
        if vertical_rays == 1:
            elevation = np.zeros(1)
        else:
            elevation = np.linspace(0.5 * vertical_fov_rad, -0.5 * vertical_fov_rad, vertical_rays)
        el, az = np.meshgrid(elevation, azimuth, indexing="ij")
        directions = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
        return RangeSensor(directions.reshape(-1, 3), vertical_rays, horizontal_rays, max_range_m)

    @staticmethod
    def depth_camera(
        width_px: int = 64,
        height_px: int = 48,
        *,
        horizontal_fov_rad: float = DEPTH_HORIZONTAL_FOV_RAD,
        vertical_fov_rad: float = DEPTH_VERTICAL_FOV_RAD,
        max_range_m: float = DEPTH_MAX_RANGE_M,
    ) -> RangeSensor:
        """Pinhole depth camera looking along body +x: one ray through each pixel centre
        (image right = body -y, image down = body -z)."""
        if width_px < 1 or height_px < 1:
            raise ValueError("a camera needs at least one pixel")
        if not (0.0 < horizontal_fov_rad < math.pi and 0.0 < vertical_fov_rad < math.pi):
            raise ValueError("camera fields of view must be between 0 and pi")
        u = math.tan(0.5 * horizontal_fov_rad) * ((2.0 * (np.arange(width_px) + 0.5) / width_px) - 1.0)
        v = math.tan(0.5 * vertical_fov_rad) * ((2.0 * (np.arange(height_px) + 0.5) / height_px) - 1.0)
        vv, uu = np.meshgrid(v, u, indexing="ij")
        directions = np.stack([np.ones_like(uu), -uu, -vv], axis=-1).reshape(-1, 3)
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return RangeSensor(directions, height_px, width_px, max_range_m)

    def depth_from_range(self, ranges_m: np.ndarray) -> np.ndarray:
        """Camera depth (distance along body +x) [m] from ranges (..., rays) [m]."""
        return ranges_m * self.directions_body[:, 0]


@dataclass(frozen=True, slots=True)
class Scan:
    """One reading of N agents' sensors.

    Attributes:
        origins_m: sensor positions [m; ENU], shape (N, 3).
        directions: unit ray directions [ENU world], shape (N, R, 3).
        ranges_m: measured range [m], shape (N, R); max_range_m where nothing was hit.
        hit: whether the ray met an obstacle within range, shape (N, R) bool.
        max_range_m: the sensor's range [m].
    """

    origins_m: np.ndarray
    directions: np.ndarray
    ranges_m: np.ndarray
    hit: np.ndarray
    max_range_m: float

    @property
    def endpoints_m(self) -> np.ndarray:
        """Where each ray ends (hit point or max-range point) [m; ENU], shape (N, R, 3)."""
        return self.origins_m[:, None, :] + self.ranges_m[..., None] * self.directions

    def point_cloud(self) -> tuple[np.ndarray, np.ndarray]:
        """Hit points [m; ENU] (K, 3) of all agents and the agent index (K,) of each."""
        agent, ray = np.nonzero(self.hit)
        return self.endpoints_m[agent, ray], agent


def cast(
    world: World,
    sensor: RangeSensor,
    positions_m: np.ndarray,
    quaternions: np.ndarray | None = None,
    *,
    range_noise_std_m: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Scan:
    """Cast every agent's sensor rays against the world's obstacles.

    Args:
        world: the virtual world.
        sensor: ray layout and range.
        positions_m: sensor positions [m; ENU], shape (N, 3).
        quaternions: attitudes wxyz body->world, shape (N, 4); None: level, facing east.
        range_noise_std_m: standard deviation of Gaussian noise added to hit ranges [m].
        rng: random generator for the noise (required when range_noise_std_m > 0).

    Returns:
        The scan; ranges of hits are clipped to [0, max_range_m] after adding noise.
    """
    positions = np.atleast_2d(np.asarray(positions_m, dtype=float))
    n = positions.shape[0]
    if quaternions is None:
        directions = np.broadcast_to(sensor.directions_body, (n, sensor.ray_count, 3))
    else:
        rotation = quat_to_rotation(np.atleast_2d(np.asarray(quaternions, dtype=float)))
        directions = np.einsum("nij,rj->nri", rotation, sensor.directions_body)
    origins = np.broadcast_to(positions[:, None, :], directions.shape)
    distance = world.raycast(origins.reshape(-1, 3), directions.reshape(-1, 3), sensor.max_range_m)
    distance = distance.reshape(n, sensor.ray_count)
    hit = np.isfinite(distance)
    ranges = np.where(hit, distance, sensor.max_range_m)
    if range_noise_std_m > 0.0:
        if rng is None:
            raise ValueError("range noise needs a random generator (rng)")
        noisy = ranges + rng.normal(0.0, range_noise_std_m, ranges.shape)
        ranges = np.where(hit, np.clip(noisy, 0.0, sensor.max_range_m), ranges)
    return Scan(positions, np.ascontiguousarray(directions), ranges, hit, float(sensor.max_range_m))
