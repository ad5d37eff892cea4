"""Virtual obstacle world (DESIGN §5): obstacles, geofence, voxel map, collision checks, simulated sensors.

Pure code over arrays (ENU world frame, metres); the only I/O is `load_world`, which reads
`configs/worlds/*.yaml`. See docs/architecture.md, "Virtual world".
"""

from gcs.virtual_world.collision import CollisionEvent, SwarmCollisionReport, check_swarm_collisions
from gcs.virtual_world.generators import generate_forest
from gcs.virtual_world.geofence import AxisAlignedBox, Geofence
from gcs.virtual_world.local_map import LocalMaps, LogOddsParams
from gcs.virtual_world.primitives import Boxes, Cylinders, Spheres
from gcs.virtual_world.sensor import RangeSensor, Scan, cast
from gcs.virtual_world.voxel_map import OccupancyGrid, VoxelMap, rasterize
from gcs.virtual_world.world import NO_OBSTACLE, OBSTACLE_KINDS, NearestObstacle, World
from gcs.virtual_world.world_file import WorldFile, available_worlds, build_world, load_world

__all__ = [
    "NO_OBSTACLE",
    "OBSTACLE_KINDS",
    "AxisAlignedBox",
    "Boxes",
    "CollisionEvent",
    "Cylinders",
    "Geofence",
    "LocalMaps",
    "LogOddsParams",
    "NearestObstacle",
    "OccupancyGrid",
    "RangeSensor",
    "Scan",
    "Spheres",
    "SwarmCollisionReport",
    "VoxelMap",
    "World",
    "WorldFile",
    "available_worlds",
    "build_world",
    "cast",
    "check_swarm_collisions",
    "generate_forest",
    "load_world",
    "rasterize",
]
