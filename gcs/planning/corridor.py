"""Path shortcutting and the safe flight corridor (Gestelt pipeline, DESIGN §4).

The A* cell path is shortened greedily (from each anchor, jump to the farthest later path
cell in free line of sight), then every straight piece gets an axis-aligned box of free
cells: the seed is the bounding box of the piece's two end cells (split at the middle A*
cell while the seed holds an occupied cell; two consecutive A* cells always give a free
seed because A* does not cut corners), grown face by face, one cell layer at a time, while
the new layer is free and the box stays within `max_growth_m` of its seed (the "convex
boxes around the path" corridor of Gestelt, in the spirit of Liu et al. 2017 safe flight
corridors). Free-ness of a box is one lookup in a 3-D prefix-sum table. Consecutive boxes
share the waypoint between them, so the corridor is connected.

The shortcut, the seed splitting and the box growth run compiled, in one call
(`gcs.planning.corridor_compiled`); the Python versions here (`reference_shortcut`,
`reference_grow_box`, `reference_corridor_cells`) are the references they are tested against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.planning.grid import PlanningGrid

_FACES = ((0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1))
"""Faces of a box as (axis, side): side 0 grows the low corner down, side 1 the high corner up."""


@dataclass(frozen=True, slots=True)
class Corridor:
    """A piecewise-straight path and one free box per piece.

    Attributes:
        waypoints_m: path vertices [m; ENU], shape (M + 1, 3).
        boxes_m: box of each piece, rows (min corner, max corner) [m; ENU], shape (M, 2, 3);
            piece i (waypoints i -> i + 1) lies inside box i.
    """

    waypoints_m: np.ndarray
    boxes_m: np.ndarray

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Points (S, 3) [m] inside at least one box (surface included) -> bool (S,)."""
        points = np.atleast_2d(points)
        inside = (points[:, None, :] >= self.boxes_m[None, :, 0]) & (points[:, None, :] <= self.boxes_m[None, :, 1])
        return np.any(np.all(inside, axis=-1), axis=1)


def _box_free(table: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
    """No occupied cell in the inclusive cell box [low, high], via prefix sums (inclusion-exclusion)."""
    x0, y0, z0 = (int(v) for v in low)
    x1, y1, z1 = (int(v) + 1 for v in high)
    total = (
        table[x1, y1, z1]
        - table[x0, y1, z1]
        - table[x1, y0, z1]
        - table[x1, y1, z0]
        + table[x0, y0, z1]
        + table[x0, y1, z0]
        + table[x1, y0, z0]
        - table[x0, y0, z0]
    )
    return bool(total == 0)


def shortcut(grid: PlanningGrid, cells: np.ndarray) -> list[int]:
    """Indices into `cells` (P, 3) of the greedy line-of-sight shortcut, first and last included."""
    from gcs.planning.corridor_compiled import shortcut_kernel  # numba loads only where planning runs

    centres = np.ascontiguousarray(grid.centre_of(cells), dtype=float)
    origin = np.asarray(grid.origin_m, dtype=float)
    return [int(v) for v in shortcut_kernel(grid.free, origin, float(grid.resolution_m), centres)]


def reference_shortcut(grid: PlanningGrid, cells: np.ndarray) -> list[int]:
    """`shortcut` in plain Python (the reference of the compiled kernel)."""
    centres = grid.centre_of(cells)
    keep = [0]
    anchor = 0
    last = cells.shape[0] - 1
    while anchor < last:
        reach = anchor + 1
        for candidate in range(anchor + 2, last + 1):
            if grid.segment_free(centres[anchor], centres[candidate]):
                reach = candidate
            else:
                break
        keep.append(reach)
        anchor = reach
    return keep


def _seeded_pieces(table: np.ndarray, cells: np.ndarray, keep: list[int]) -> list[tuple[int, int]]:
    """Split shortcut pieces (a, b) at the middle path cell until each seed box is free."""
    pieces: list[tuple[int, int]] = []
    stack = [(keep[i], keep[i + 1]) for i in range(len(keep) - 1)][::-1]
    while stack:
        a, b = stack.pop()
        low, high = np.minimum(cells[a], cells[b]), np.maximum(cells[a], cells[b])
        if b - a <= 1 or _box_free(table, low, high):
            pieces.append((a, b))
            continue
        middle = (a + b) // 2
        stack.extend([(middle, b), (a, middle)])
    return pieces


def grow_box(table: np.ndarray, low: np.ndarray, high: np.ndarray, limit_low: np.ndarray,
             limit_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Grow the free cell box [low, high] face by face inside [limit_low, limit_high] (inclusive cells)."""
    from gcs.planning.corridor_compiled import grow_box_kernel

    def cells(v: np.ndarray) -> np.ndarray:
        return np.asarray(v, dtype=np.int64)

    grown: tuple[np.ndarray, np.ndarray] = grow_box_kernel(table, cells(low), cells(high), cells(limit_low),
                                                           cells(limit_high))  # fmt: skip
    return grown


def reference_grow_box(table: np.ndarray, low: np.ndarray, high: np.ndarray, limit_low: np.ndarray,
                       limit_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """`grow_box` in plain Python (the reference of the compiled kernel)."""
    low, high = low.copy(), high.copy()
    growing = [True] * len(_FACES)
    while any(growing):
        for face, (axis, side) in enumerate(_FACES):
            if not growing[face]:
                continue
            new_low, new_high = low.copy(), high.copy()
            if side == 0:
                new_low[axis] -= 1
                layer_low, layer_high = new_low.copy(), high.copy()
                layer_high[axis] = new_low[axis]
                valid = new_low[axis] >= limit_low[axis]
            else:
                new_high[axis] += 1
                layer_low, layer_high = low.copy(), new_high.copy()
                layer_low[axis] = new_high[axis]
                valid = new_high[axis] <= limit_high[axis]
            if valid and _box_free(table, layer_low, layer_high):
                low, high = new_low, new_high
            else:
                growing[face] = False
    return low, high


def corridor_cells(
    grid: PlanningGrid, table: np.ndarray, cells: np.ndarray, growth_cells: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Piece ends (K + 1,) into `cells` (P >= 2, 3) and inclusive cell boxes low, high (K, 3) of each piece.

    The shortcut, the seed splitting and the box growth in one compiled call
    (`corridor_compiled.corridor_cells_kernel`); `reference_corridor_cells` is the Python reference.
    """
    from gcs.planning.corridor_compiled import corridor_cells_kernel

    result: tuple[np.ndarray, np.ndarray, np.ndarray] = corridor_cells_kernel(
        grid.free, table, np.asarray(grid.origin_m, dtype=float), float(grid.resolution_m),
        np.ascontiguousarray(cells, dtype=np.int64), int(growth_cells),
    )  # fmt: skip
    return result


def reference_corridor_cells(
    grid: PlanningGrid, table: np.ndarray, cells: np.ndarray, growth_cells: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`corridor_cells` from the Python references (`reference_shortcut`, `reference_grow_box`)."""
    pieces = _seeded_pieces(table, cells, reference_shortcut(grid, cells))
    upper = np.array(grid.shape) - 1
    low = np.empty((len(pieces), 3), dtype=np.int64)
    high = np.empty((len(pieces), 3), dtype=np.int64)
    for row, (a, b) in enumerate(pieces):
        seed_low, seed_high = np.minimum(cells[a], cells[b]), np.maximum(cells[a], cells[b])
        low[row], high[row] = reference_grow_box(table, seed_low, seed_high, np.maximum(seed_low - growth_cells, 0),
                                                 np.minimum(seed_high + growth_cells, upper))  # fmt: skip
    ends = np.array([pieces[0][0]] + [b for _, b in pieces], dtype=np.int64)
    return ends, low, high


def build_corridor(
    grid: PlanningGrid,
    cells: np.ndarray,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    *,
    max_growth_m: float,
    table: np.ndarray | None = None,
) -> Corridor:
    """Shortcut an A* path and put a free box around each straight piece.

    Args:
        grid: the planning grid the path was found on.
        cells: A* path cells (P, 3) int, P >= 1, start cell first.
        start_m: exact start point [m] (inside the first cell).
        goal_m: exact goal point [m] (inside the last cell).
        max_growth_m: how far each box may grow beyond its seed on every side [m].
        table: `grid.summed_occupancy()`, passed in to reuse it across calls.
    """
    table = grid.summed_occupancy() if table is None else table
    if cells.shape[0] == 1:
        cells = np.vstack([cells, cells])
    growth = max(0, int(np.floor(max_growth_m / grid.resolution_m)))
    ends, low, high = corridor_cells(grid, table, cells, growth)
    half = 0.5 * grid.resolution_m
    boxes = np.stack([grid.centre_of(low) - half, grid.centre_of(high) + half], axis=1)
    waypoints = grid.centre_of(cells[ends])
    waypoints[0], waypoints[-1] = start_m, goal_m
    return Corridor(waypoints, boxes)
