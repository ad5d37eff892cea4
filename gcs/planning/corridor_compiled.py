"""Compiled (numba) kernels of the corridor stage: line-of-sight shortcutting and box growth.

Each kernel does exactly what its Python reference in `gcs.planning.corridor` does
(`reference_shortcut`, `reference_grow_box`; the tests compare them), only without the
per-call overhead of numpy on tiny arrays, which dominated the corridor stage (tens of
thousands of 3-element operations per replan).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_SAMPLES_PER_CELL = 4.0
"""Line-of-sight samples per cell length [1/cell] (as `PlanningGrid.segment_free`)."""


@njit(cache=True)
def _segment_free(
    free: np.ndarray, origin: np.ndarray, resolution_m: float, start: np.ndarray, end: np.ndarray
) -> bool:
    """`PlanningGrid.segment_free`: every cell of the segment [m] (sampled at a quarter cell) is free."""
    delta = end - start
    length = np.sqrt(delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2])
    samples = max(2, int(np.ceil(_SAMPLES_PER_CELL * length / resolution_m)) + 1)
    step = 1.0 / (samples - 1)
    for s in range(samples):
        t = 1.0 if s == samples - 1 else s * step
        i = int(np.rint((start[0] + t * delta[0] - origin[0]) / resolution_m))
        j = int(np.rint((start[1] + t * delta[1] - origin[1]) / resolution_m))
        k = int(np.rint((start[2] + t * delta[2] - origin[2]) / resolution_m))
        i = min(max(i, 0), free.shape[0] - 1)
        j = min(max(j, 0), free.shape[1] - 1)
        k = min(max(k, 0), free.shape[2] - 1)
        if not free[i, j, k]:
            return False
    return True


@njit(cache=True)
def shortcut_kernel(free: np.ndarray, origin: np.ndarray, resolution_m: float, centres: np.ndarray) -> np.ndarray:
    """Indices into `centres` (P, 3) [m] kept by the greedy line-of-sight shortcut -> int64 (K,)."""
    last = centres.shape[0] - 1
    keep = np.empty(last + 1, dtype=np.int64)
    keep[0] = 0
    count = 1
    anchor = 0
    while anchor < last:
        reach = anchor + 1
        for candidate in range(anchor + 2, last + 1):
            if _segment_free(free, origin, resolution_m, centres[anchor], centres[candidate]):
                reach = candidate
            else:
                break
        keep[count] = reach
        count += 1
        anchor = reach
    return keep[:count]


@njit(cache=True, inline="always")
def _box_free(table: np.ndarray, x0: int, y0: int, z0: int, x1: int, y1: int, z1: int) -> bool:
    """No occupied cell in the inclusive cell box [x0..x1, y0..y1, z0..z1] (prefix-sum lookup)."""
    x1, y1, z1 = x1 + 1, y1 + 1, z1 + 1
    total = (
        table[x1, y1, z1] - table[x0, y1, z1] - table[x1, y0, z1] - table[x1, y1, z0]
        + table[x0, y0, z1] + table[x0, y1, z0] + table[x1, y0, z0] - table[x0, y0, z0]
    )  # fmt: skip
    return total == 0


@njit(cache=True)
def grow_box_kernel(
    table: np.ndarray, low: np.ndarray, high: np.ndarray, limit_low: np.ndarray, limit_high: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """`reference_grow_box`: grow the free cell box face by face (order -x, +x, -y, +y, -z, +z) within the limits."""
    low, high = low.copy(), high.copy()
    growing = np.ones(6, dtype=np.bool_)
    while growing.any():
        for face in range(6):
            if not growing[face]:
                continue
            axis, side = face // 2, face % 2
            layer_low, layer_high = low.copy(), high.copy()
            if side == 0:
                layer_low[axis] -= 1
                layer_high[axis] = layer_low[axis]
                valid = layer_low[axis] >= limit_low[axis]
            else:
                layer_high[axis] += 1
                layer_low[axis] = layer_high[axis]
                valid = layer_high[axis] <= limit_high[axis]
            if valid and _box_free(table, layer_low[0], layer_low[1], layer_low[2],
                                   layer_high[0], layer_high[1], layer_high[2]):  # fmt: skip
                if side == 0:
                    low[axis] -= 1
                else:
                    high[axis] += 1
            else:
                growing[face] = False
    return low, high


@njit(cache=True)
def corridor_cells_kernel(
    free: np.ndarray, table: np.ndarray, origin: np.ndarray, resolution_m: float, cells: np.ndarray, growth: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cell stages of `build_corridor` in one call: shortcut, seed splitting and box growth.

    Args:
        free: (X, Y, Z) bool free cells; table: their occupied-cell prefix sums (X+1, Y+1, Z+1).
        origin: centre of cell (0, 0, 0) [m]; resolution_m: cell edge [m].
        cells: A* path cells (P, 3) int64, P >= 2.
        growth: how far each box may grow beyond its seed [cells].

    Returns:
        (ends (K + 1,) int64: indices into `cells` of the piece ends, the first 0;
        low (K, 3) and high (K, 3) int64: the inclusive cell box of each piece), as
        `reference_shortcut`, `_seeded_pieces` and `reference_grow_box` give them.
    """
    centres = np.empty((cells.shape[0], 3))
    for p in range(cells.shape[0]):
        for axis in range(3):
            centres[p, axis] = origin[axis] + resolution_m * cells[p, axis]
    keep = shortcut_kernel(free, origin, resolution_m, centres)
    # Seed splitting, depth first in path order (as the reference's stack): a piece whose seed box holds
    # an occupied cell is split at its middle path cell.
    capacity = cells.shape[0]
    ends = np.empty(capacity, dtype=np.int64)
    ends[0] = keep[0]
    count = 1
    stack_a = np.empty(capacity, dtype=np.int64)
    stack_b = np.empty(capacity, dtype=np.int64)
    top = 0
    for q in range(keep.shape[0] - 1, 0, -1):
        stack_a[top], stack_b[top] = keep[q - 1], keep[q]
        top += 1
    while top > 0:
        top -= 1
        a, b = stack_a[top], stack_b[top]
        x0, y0, z0 = min(cells[a, 0], cells[b, 0]), min(cells[a, 1], cells[b, 1]), min(cells[a, 2], cells[b, 2])
        x1, y1, z1 = max(cells[a, 0], cells[b, 0]), max(cells[a, 1], cells[b, 1]), max(cells[a, 2], cells[b, 2])
        if b - a <= 1 or _box_free(table, x0, y0, z0, x1, y1, z1):
            ends[count] = b
            count += 1
            continue
        middle = (a + b) // 2
        stack_a[top], stack_b[top] = middle, b
        stack_a[top + 1], stack_b[top + 1] = a, middle
        top += 2
    pieces = count - 1
    low = np.empty((pieces, 3), dtype=np.int64)
    high = np.empty((pieces, 3), dtype=np.int64)
    upper = np.empty(3, dtype=np.int64)
    for axis in range(3):
        upper[axis] = free.shape[axis] - 1
    for piece in range(pieces):
        a, b = ends[piece], ends[piece + 1]
        seed_low = np.minimum(cells[a], cells[b])
        seed_high = np.maximum(cells[a], cells[b])
        limit_low = np.maximum(seed_low - growth, 0)
        limit_high = np.minimum(seed_high + growth, upper)
        grown_low, grown_high = grow_box_kernel(table, seed_low, seed_high, limit_low, limit_high)
        low[piece] = grown_low
        high[piece] = grown_high
    return ends[:count], low, high
