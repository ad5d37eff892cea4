"""The A* kernel of `gcs.planning.astar`, compiled with numba (same moves, costs, heuristic and ties).

`SearchGrid.reference_search` is the plain-Python search this kernel must agree with (the
tests compare both, and both against brute-force Dijkstra). The kernel works on the same
flat padded arrays: a move mask per cell (bit b set: NEIGHBOUR_OFFSETS[b] allowed, no
corner cutting), a cost factor per cell, the 26 flat offsets and move lengths [m].

The open list is a binary heap on three parallel arrays (f, h, node), ordered like the
reference's heapq tuples: by f, then h (ties towards the goal), then node index. Every key
is unique (a node is pushed again only with a strictly smaller g), so the pop order, and
therefore the path, does not depend on the heap's internal layout.

Per-search state (best g, parent, open/closed) lives in workspace arrays owned by the
caller and is invalidated by a search *stamp* instead of being cleared, so a search costs
what it expands, not the size of the grid. Not reentrant: one search per workspace at a time.

The first call compiles (about a second; cached on disk by numba afterwards, `cache=True`);
`warm_up()` does it on a tiny grid so it happens when a planner is built, not in a loop.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from gcs.planning.astar import SearchGrid

_SQRT2 = math.sqrt(2.0)
_SQRT3 = math.sqrt(3.0)
_MOVES = 26
_INITIAL_HEAP = 4096
"""Initial capacity of the open list [entries]; doubled when full."""


@njit(cache=True, inline="always")
def _before(f: np.ndarray, h: np.ndarray, n: np.ndarray, a: int, b: int) -> bool:
    """Heap entry a orders before b: by f, then h, then node (as the reference's tuples)."""
    if f[a] != f[b]:
        return f[a] < f[b]
    if h[a] != h[b]:
        return h[a] < h[b]
    return n[a] < n[b]


@njit(cache=True)
def _sift_up(f: np.ndarray, h: np.ndarray, n: np.ndarray, position: int) -> None:
    while position > 0:
        up = (position - 1) >> 1
        if not _before(f, h, n, position, up):
            return
        f[position], f[up] = f[up], f[position]
        h[position], h[up] = h[up], h[position]
        n[position], n[up] = n[up], n[position]
        position = up


@njit(cache=True)
def _sift_down(f: np.ndarray, h: np.ndarray, n: np.ndarray, size: int) -> None:
    position = 0
    while True:
        left = 2 * position + 1
        if left >= size:
            return
        child = left
        if left + 1 < size and _before(f, h, n, left + 1, left):
            child = left + 1
        if not _before(f, h, n, child, position):
            return
        f[position], f[child] = f[child], f[position]
        h[position], h[child] = h[child], h[position]
        n[position], n[child] = n[child], n[position]
        position = child


@njit(cache=True)
def astar_kernel(
    mask: np.ndarray,
    cost: np.ndarray,
    offsets: np.ndarray,
    lengths_m: np.ndarray,
    stride_x: int,
    stride_y: int,
    start: int,
    goal: int,
    max_expansions: int,
    blocked: np.ndarray,
    resolution_m: float,
    best: np.ndarray,
    parent: np.ndarray,
    seen: np.ndarray,
    closed: np.ndarray,
    stamp: int,
    heuristic_weight: float,
) -> tuple[np.ndarray, float, int]:
    """A* from flat padded cell `start` to `goal` (both free; `goal` not blocked).

    Args:
        mask: int64 (S,) move bits per flat padded cell.
        cost: float64 (S,) cost factor >= 1 per cell.
        offsets: int64 (26,) flat offsets of the moves; lengths_m: float64 (26,) their lengths [m].
        stride_x, stride_y: flat strides of the padded grid's first two axes (the third is 1).
        blocked: int64 (B,) flat cells treated as occupied (the start never is).
        resolution_m: cell edge [m] (heuristic scale).
        best, parent, seen, closed: workspaces (S,) float64, int64, int32, int32.
        stamp: this search's stamp (> every stamp used before in `seen` / `closed`).
        heuristic_weight: f = g + w h (w = 1: optimal A*; w > 1: weighted A*, cost <= w x optimal).

    Returns:
        (flat cells start..goal, or empty when no path; path cost [m]; expansions made).
    """
    size = cost.shape[0]
    for b in range(blocked.shape[0]):
        cell = blocked[b]
        if 0 <= cell < size:
            closed[cell] = stamp
    closed[start] = 0
    gi = goal // stride_x
    gj = (goal - gi * stride_x) // stride_y
    gk = goal - gi * stride_x - gj * stride_y
    c3 = (_SQRT3 - _SQRT2) * resolution_m
    c2 = (_SQRT2 - 1.0) * resolution_m
    si = start // stride_x
    sj = (start - si * stride_x) // stride_y
    sk = start - si * stride_x - sj * stride_y
    d0, d1, d2 = abs(si - gi), abs(sj - gj), abs(sk - gk)
    # Sorted ascending as in `octile_distance` (the same float operations as the reference's h0).
    if d0 > d1:
        d0, d1 = d1, d0
    if d1 > d2:
        d1, d2 = d2, d1
    if d0 > d1:
        d0, d1 = d1, d0
    h0 = ((_SQRT3 - _SQRT2) * d0 + (_SQRT2 - 1.0) * d1 + d2) * resolution_m
    capacity = _INITIAL_HEAP
    heap_f = np.empty(capacity)
    heap_h = np.empty(capacity)
    heap_n = np.empty(capacity, dtype=np.int64)
    heap_f[0], heap_h[0], heap_n[0] = heuristic_weight * h0, h0, start
    size_heap = 1
    best[start] = 0.0
    parent[start] = -1
    seen[start] = stamp
    expansions = 0
    found = False
    while size_heap > 0:
        node = heap_n[0]
        size_heap -= 1
        if size_heap > 0:
            heap_f[0], heap_h[0], heap_n[0] = heap_f[size_heap], heap_h[size_heap], heap_n[size_heap]
            _sift_down(heap_f, heap_h, heap_n, size_heap)
        if closed[node] == stamp:
            continue
        if node == goal:
            found = True
            break
        closed[node] = stamp
        expansions += 1
        if expansions > max_expansions:
            break
        g_node = best[node]
        c_node = 0.5 * cost[node]
        moves = mask[node]
        for bit in range(_MOVES):
            if not (moves >> bit) & 1:
                continue
            nxt = node + offsets[bit]
            if closed[nxt] == stamp:
                continue
            tentative = g_node + lengths_m[bit] * (c_node + 0.5 * cost[nxt])
            if seen[nxt] != stamp or tentative < best[nxt]:
                seen[nxt] = stamp
                best[nxt] = tentative
                parent[nxt] = node
                i = nxt // stride_x
                j = (nxt - i * stride_x) // stride_y
                k = nxt - i * stride_x - j * stride_y
                a = abs(i - gi)
                b_ = abs(j - gj)
                c = abs(k - gk)
                if a < b_:
                    a, b_ = b_, a
                if b_ < c:
                    b_, c = c, b_
                    if a < b_:
                        a, b_ = b_, a
                h = c3 * c + c2 * b_ + resolution_m * a
                if size_heap == capacity:
                    capacity *= 2
                    grown_f = np.empty(capacity)
                    grown_h = np.empty(capacity)
                    grown_n = np.empty(capacity, dtype=np.int64)
                    grown_f[:size_heap] = heap_f[:size_heap]
                    grown_h[:size_heap] = heap_h[:size_heap]
                    grown_n[:size_heap] = heap_n[:size_heap]
                    heap_f, heap_h, heap_n = grown_f, grown_h, grown_n
                heap_f[size_heap], heap_h[size_heap], heap_n[size_heap] = tentative + heuristic_weight * h, h, nxt
                _sift_up(heap_f, heap_h, heap_n, size_heap)
                size_heap += 1
    if not found:
        return np.empty(0, dtype=np.int64), math.inf, expansions
    length = 0
    node = goal
    while node != -1:
        length += 1
        node = parent[node]
    path = np.empty(length, dtype=np.int64)
    node = goal
    for index in range(length - 1, -1, -1):
        path[index] = node
        node = parent[node]
    return path, best[goal], expansions


def warm_up() -> float:
    """Compile (or load from numba's cache) the planning kernels on a tiny grid; returns the time it took [s].

    Covers this A* kernel, the corridor kernels (`gcs.planning.corridor_compiled`) and the
    trajectory evaluation (`gcs.planning.trajectory_compiled`).
    """
    from gcs.planning.corridor_compiled import corridor_cells_kernel, grow_box_kernel, shortcut_kernel
    from gcs.planning.trajectory import Polynomial, minimum_jerk_fast
    from gcs.planning.trajectory_compiled import corridor_samples_kernel

    began = time.perf_counter()
    free = np.ones((3, 3, 3), dtype=bool)
    grid = SearchGrid(free, 1.0)
    grid.search((0, 0, 0), (2, 2, 2), blocked={grid.flat((1, 1, 1))})
    shortcut_kernel(free, np.zeros(3), 1.0, np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]))
    table = np.zeros((4, 4, 4), dtype=np.int32)
    cell = np.ones(3, dtype=np.int64)
    grow_box_kernel(table, cell, cell, cell - 1, cell + 1)
    corridor_cells_kernel(free, table, np.zeros(3), 1.0, np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2]]), 1)
    Polynomial.hold(np.zeros(3), 0.0).sample(np.zeros(2))
    minimum_jerk_fast(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), np.ones(1), np.zeros(3), np.zeros(3))
    corridor_samples_kernel(np.zeros((1, 3)), np.zeros(1, dtype=np.int64), np.zeros((1, 2, 3)),
                            np.zeros((1, 1, 1)), np.zeros(3), 1.0, 0.5, 0.0, 0.0)  # fmt: skip
    return time.perf_counter() - began
