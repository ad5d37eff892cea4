"""Compiled (numba) kernels of the sensed maps: log-odds integration in place, and the prefix sums of a grid.

Does exactly what `gcs.virtual_world.local_map.LocalMaps.integrate` does (its numpy reference;
the tests compare them): rays sampled every half voxel, free up to half a voxel before a hit
(to the end on a miss), each voxel updated at most once per scan and agent, hits winning over
misses, clamped. It writes into the maps instead of copying them and returns the voxels whose
occupied state changed, so a tick costs the samples of the scan rather than the size of the maps.
`summed_occupancy_kernel` is `PlanningGrid.summed_occupancy` (the corridor's box lookups) in one pass,
rebuilt for an agent whenever its sensed grid changed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_SAMPLE_STEP_FRACTION = 0.5
"""Step along a ray as a fraction of the voxel size [-] (as `gcs.virtual_world.local_map`)."""
_HIT, _FREE, _APPLIED = 1, 2, 3
"""Marks of a voxel in the current scan (added to the scan's base mark)."""


@njit(cache=True)
def integrate_kernel(
    log_odds: np.ndarray,
    marks: np.ndarray,
    mark_base: int,
    start: np.ndarray,
    direction: np.ndarray,
    ranges_m: np.ndarray,
    hit: np.ndarray,
    agent_of_ray: np.ndarray,
    samples_t: np.ndarray,
    resolution_m: float,
    miss_log_odds: float,
    hit_log_odds: float,
    min_log_odds: float,
    max_log_odds: float,
    occupied_log_odds: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate one scan of all agents into `log_odds` (N, X, Y, Z) float32, in place.

    Args:
        marks: int64 (N * X * Y * Z,) scratch marks; every value must be below `mark_base`.
        mark_base: this scan's base mark (the caller adds 4 per scan).
        start: ray starts in voxel units of the ray's agent's grid, float32 (R, 3).
        direction: ray directions in voxel units, float32 (R, 3).
        ranges_m: measured ranges (R,) [m]; hit: (R,) bool; agent_of_ray: (R,) int64.
        samples_t: sample distances along a ray [m], float32 (S,).

    Returns:
        (flat voxels that became occupied, flat voxels that stopped being occupied).
    """
    _, nx, ny, nz = log_odds.shape
    flat_map = log_odds.reshape(-1)
    rays = ranges_m.shape[0]
    became = np.empty(rays * (samples_t.shape[0] + 1), dtype=np.int64)
    ceased = np.empty(rays * (samples_t.shape[0] + 1), dtype=np.int64)
    n_became = 0
    n_ceased = 0
    hit_voxel = np.full(rays, -1, dtype=np.int64)
    for r in range(rays):  # hit voxels first: a voxel hit by one ray is not cleared by another
        if not hit[r]:
            continue
        i = math.floor(start[r, 0] + ranges_m[r] * direction[r, 0])
        j = math.floor(start[r, 1] + ranges_m[r] * direction[r, 1])
        k = math.floor(start[r, 2] + ranges_m[r] * direction[r, 2])
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz:
            v = ((agent_of_ray[r] * nx + i) * ny + j) * nz + k
            hit_voxel[r] = v
            marks[v] = mark_base + _HIT
    for r in range(rays):
        limit = ranges_m[r] - 0.5 * resolution_m if hit[r] else ranges_m[r]
        a = agent_of_ray[r]
        entered = False
        for s in range(samples_t.shape[0]):
            t = samples_t[s]
            if not t < limit:
                break
            i = math.floor(start[r, 0] + t * direction[r, 0])
            j = math.floor(start[r, 1] + t * direction[r, 1])
            k = math.floor(start[r, 2] + t * direction[r, 2])
            if not (0 <= i < nx and 0 <= j < ny and 0 <= k < nz):
                if entered:  # the grid is a box: a straight ray that left it does not come back
                    break
                continue
            entered = True
            v = ((a * nx + i) * ny + j) * nz + k
            if marks[v] >= mark_base:  # already updated in this scan, or hit
                continue
            marks[v] = mark_base + _FREE
            before = flat_map[v] > occupied_log_odds
            flat_map[v] = max(flat_map[v] + miss_log_odds, min_log_odds)
            if before and not flat_map[v] > occupied_log_odds:
                ceased[n_ceased] = v
                n_ceased += 1
    for r in range(rays):
        v = hit_voxel[r]
        if v < 0 or marks[v] != mark_base + _HIT:
            continue
        marks[v] = mark_base + _APPLIED
        before = flat_map[v] > occupied_log_odds
        flat_map[v] = min(flat_map[v] + hit_log_odds, max_log_odds)
        if not before and flat_map[v] > occupied_log_odds:
            became[n_became] = v
            n_became += 1
    return became[:n_became], ceased[:n_ceased]


def warm_up() -> float:
    """Compile (or load from numba's cache) `integrate_kernel` on a tiny map; returns the time it took [s]."""
    import time

    began = time.perf_counter()
    log_odds = np.zeros((1, 2, 2, 2), dtype=np.float32)
    rays = np.zeros((1, 3), dtype=np.float32)
    integrate_kernel(
        log_odds, np.zeros(8, dtype=np.int64), 4, rays, rays + 1.0, np.ones(1), np.ones(1, dtype=bool),
        np.zeros(1, dtype=np.int64), np.full(1, 0.5, dtype=np.float32), 1.0, -0.4, 0.85, -2.0, 3.5, 0.0,
    )  # fmt: skip
    summed_occupancy_kernel(np.ones((2, 2, 2), dtype=bool))
    return time.perf_counter() - began


@njit(cache=True)
def summed_occupancy_kernel(free: np.ndarray) -> np.ndarray:
    """`PlanningGrid.summed_occupancy` of a free grid (X, Y, Z) bool: prefix sums (X+1, Y+1, Z+1) int32.

    One pass of running sums per axis (numpy's three `cumsum`s cost ~15 ms on a 200 x 200 x 20 grid).
    """
    nx, ny, nz = free.shape
    table = np.zeros((nx + 1, ny + 1, nz + 1), dtype=np.int32)
    for i in range(nx):
        for j in range(ny):
            running = 0
            for k in range(nz):
                running += 0 if free[i, j, k] else 1
                table[i + 1, j + 1, k + 1] = running
    for i in range(1, nx + 1):
        for j in range(2, ny + 1):
            for k in range(1, nz + 1):
                table[i, j, k] += table[i, j - 1, k]
    for i in range(2, nx + 1):
        for j in range(1, ny + 1):
            for k in range(1, nz + 1):
                table[i, j, k] += table[i - 1, j, k]
    return table
