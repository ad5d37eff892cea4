"""Virtual-world timings: voxel map build, swarm collision check, distance queries, sensor scans.

Rows (median of repeats, wall-clock, one process):
  - voxel map of a world at a resolution (analytic rasterisation + signed EDT);
  - swarm collision check of N agents scattered over the default forest (k-d tree broad
    phase above 64 agents), equal and unequal radii;
  - exact World.distance at 100k points;
  - a lidar (360 x 16 rays, 10 m) and a depth camera (64 x 48, 5 m) scan for N agents, and
    the log-odds update of their local maps (10 x 10 x 4 m at 0.2 m).

Run: `.venv/bin/python benchmarks/virtual_world.py [--repeats 5]`.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from gcs.virtual_world import LocalMaps, RangeSensor, VoxelMap, cast, check_swarm_collisions, load_world

LOCAL_MAP_SIZE_M = (10.0, 10.0, 4.0)
LOCAL_MAP_RESOLUTION_M = 0.2
FLIGHT_HEIGHT_M = 1.5


def median_ms(function: Callable[[], object], repeats: int) -> float:
    function()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    forest = load_world("forest")

    for name, resolution in (("forest", 0.1), ("forest", 0.2), ("mocap_arena", 0.05), ("epfl_pillar", 0.5)):
        world = load_world(name)
        voxel_map = VoxelMap.from_world(world, resolution)
        ms = median_ms(lambda w=world, r=resolution: VoxelMap.from_world(w, r), args.repeats)
        print(f"voxel map {name:12s} @ {resolution:4.2f} m {voxel_map.grid.shape}: {ms:8.1f} ms")

    for count in (10, 100, 1000, 5000):
        positions = rng.uniform(forest.bounds.min_m, forest.bounds.max_m, (count, 3))
        radii = rng.uniform(0.05, 0.3, count)
        equal = median_ms(lambda p=positions: check_swarm_collisions(forest, p, 0.1), args.repeats * 4)
        mixed = median_ms(lambda p=positions, r=radii: check_swarm_collisions(forest, p, r), args.repeats * 4)
        print(f"collision check N={count:5d}: equal radii {equal:7.2f} ms, unequal radii {mixed:7.2f} ms")

    points = rng.uniform(forest.bounds.min_m, forest.bounds.max_m, (100_000, 3))
    distance_ms = median_ms(lambda: forest.distance(points), args.repeats)
    print(f"World.distance, 100k points, {forest.obstacle_count} pillars: {distance_ms:.1f} ms")

    for count in (1, 10, 100):
        positions = np.column_stack(
            [np.full(count, -9.0), rng.uniform(-8.0, 8.0, count), np.full(count, FLIGHT_HEIGHT_M)]
        )
        for label, sensor in (("lidar 360x16", RangeSensor.lidar()), ("depth 64x48", RangeSensor.depth_camera())):
            scan = cast(forest, sensor, positions)
            maps = LocalMaps.centred(positions, LOCAL_MAP_SIZE_M, LOCAL_MAP_RESOLUTION_M)
            cast_ms = median_ms(lambda s=sensor, p=positions: cast(forest, s, p), args.repeats)
            update_ms = median_ms(lambda m=maps, s=scan: m.integrate(s), args.repeats)
            print(f"{label} N={count:3d}: cast {cast_ms:8.1f} ms, local-map update {update_ms:8.1f} ms")


if __name__ == "__main__":
    main()
