"""A* on a 26-connected voxel grid (the front-end of the Gestelt pipeline, DESIGN §4).

Moves go to any of the 26 neighbours; a move is allowed only if every cell of the
bounding box of the two cells is free (no corner cutting), so the straight segment between
consecutive path cells never crosses an occupied cell. The cost of a move is its length
[m] times the mean of the two cells' cost factors (>= 1, larger near obstacles: the
clearance cost). The heuristic is the 3-D octile distance [m], a lower bound of the length
of any 26-connected path and consistent, so the result is optimal (Hart, Nilsson and
Raphael 1968). Ties in f are broken towards smaller h, which keeps the search narrow in
open space.

An optional heuristic weight w > 1 turns it into weighted A* (f = g + w h; Pohl 1970): with a
consistent heuristic and no re-opening of closed cells the path costs at most w times the
optimum (Likhachev, Gordon and Thrun 2003, ARA*), and far fewer cells are expanded where many
paths are nearly as short (a 3-D grid whose obstacles span its height: the optimal search
floods every height layer around each obstacle). w = 1 (the default) is plain optimal A*.

`SearchGrid` precomputes per-cell move masks, cost factors and flat offsets of the padded
grid once per map (or takes masks kept up to date by its owner: `move_masks_at` recomputes
them for a few cells after the map changed, as the sensed maps of `gcs.planning.sensed_grids` do).
`search` runs the numba-compiled kernel (`gcs.planning.astar_compiled`,
~100x faster); `reference_search` is the plain-Python search (heapq) it must agree with,
kept as the readable reference for the tests.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from gcs.planning.grid import NEIGHBOUR_OFFSETS

_SQRT2 = math.sqrt(2.0)
_SQRT3 = math.sqrt(3.0)
_STAMP_LIMIT = np.iinfo(np.int32).max
"""Search stamps are int32; at this many searches the workspaces are cleared and stamps restart."""


def octile_distance(a: tuple[int, int, int], b: tuple[int, int, int]) -> float:
    """Length of the shortest 26-connected path between two cells [cells]."""
    d = sorted((abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2])))
    return (_SQRT3 - _SQRT2) * d[0] + (_SQRT2 - 1.0) * d[1] + d[2]


def _check_weight(heuristic_weight: float) -> None:
    if not (math.isfinite(heuristic_weight) and heuristic_weight >= 1.0):
        raise ValueError(f"heuristic_weight must be a finite number >= 1 (1: optimal A*), got {heuristic_weight}")


def _move_requirements() -> tuple[tuple[tuple[int, ...], ...], ...]:
    """For each move NEIGHBOUR_OFFSETS[k], the offsets of the cells that must be free besides the start cell:
    every cell of the bounding box of the move (no corner cutting)."""
    requirements = []
    for offset in NEIGHBOUR_OFFSETS:
        axes = np.flatnonzero(offset)
        needed = []
        for subset_size in range(1, axes.size + 1):
            for subset in itertools.combinations(axes, subset_size):
                partial = np.zeros(3, dtype=int)
                partial[list(subset)] = offset[list(subset)]
                needed.append(tuple(int(v) for v in partial))
        requirements.append(tuple(needed))
    return tuple(requirements)


_MOVE_REQUIREMENTS = _move_requirements()


def move_masks_at(padded_free: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Move bits (as `SearchGrid` keeps them) of some cells of a padded free grid, int64 (C,).

    Args:
        padded_free: bool (..., X + 2, Y + 2, Z + 2), free cells with one occupied layer around
            each grid (leading axes stack independent grids, e.g. one per agent).
        cells: flat indices (C,) into `padded_free` of interior cells (not in a padding layer).
    """
    _, sy, sz = padded_free.shape[-3:]
    flat = padded_free.reshape(-1)
    cells = np.asarray(cells, dtype=np.int64)
    strides = np.array([sy * sz, sz, 1], dtype=np.int64)
    centre = flat[cells]
    masks = np.zeros(cells.shape, dtype=np.int64)
    for bit, needed in enumerate(_MOVE_REQUIREMENTS):
        allowed = centre.copy()
        for partial in needed:
            allowed &= flat[cells + int(np.dot(partial, strides))]
        masks |= allowed.astype(np.int64) << bit
    return masks


def _move_masks(padded_free: np.ndarray) -> np.ndarray:
    """Bit k set where move NEIGHBOUR_OFFSETS[k] is allowed from the cell (no corner cutting), int64 (padded shape)."""
    sx, sy, sz = padded_free.shape
    inner = (slice(1, sx - 1), slice(1, sy - 1), slice(1, sz - 1))

    def shifted(offset: tuple[int, ...]) -> np.ndarray:
        return padded_free[1 + offset[0] : sx - 1 + offset[0], 1 + offset[1] : sy - 1 + offset[1],
                           1 + offset[2] : sz - 1 + offset[2]]  # fmt: skip

    masks = np.zeros(padded_free.shape, dtype=np.int64)
    centre = padded_free[inner]
    for bit, needed in enumerate(_MOVE_REQUIREMENTS):
        allowed = centre.copy()
        for partial in needed:
            allowed &= shifted(partial)
        masks[inner] |= allowed.astype(np.int64) << bit
    return masks


@dataclass(eq=False)
class SearchWorkspace:
    """Per-cell scratch arrays of the search, shareable by grids of one shape (searches run one at a time).

    best g [m], parent, seen stamp, closed stamp: valid only where the stamp is the current search's.
    """

    size: int
    best: np.ndarray = field(init=False, repr=False)
    parent: np.ndarray = field(init=False, repr=False)
    seen: np.ndarray = field(init=False, repr=False)
    closed: np.ndarray = field(init=False, repr=False)
    stamp: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.best = np.empty(self.size)
        self.parent = np.empty(self.size, dtype=np.int64)
        self.seen = np.zeros(self.size, dtype=np.int32)
        self.closed = np.zeros(self.size, dtype=np.int32)

    @functools.cached_property
    def unit_cost(self) -> np.ndarray:
        """Move-cost factor 1 in every cell (size,), for grids without a cost field; read only by convention."""
        return np.ones(self.size)

    def next_stamp(self) -> int:
        """The stamp of a new search (clearing the stamps when they run out)."""
        if self.stamp >= _STAMP_LIMIT:
            self.seen[:] = 0
            self.closed[:] = 0
            self.stamp = 0
        self.stamp += 1
        return self.stamp


@dataclass(eq=False)
class SearchGrid:
    """A grid prepared for repeated searches: padded flat arrays and move tables.

    Args:
        free: (X, Y, Z) bool, True where the agent's centre may be.
        resolution_m: cell edge [m].
        cost_factor: optional (X, Y, Z) float >= 1 multiplying the length of moves through a cell.
        move_mask: optional flat int64 move bits of the padded grid (as `move_masks_at` gives them),
            used as is (not copied): its owner keeps it in step with `free`. None: computed here.
        workspace: optional scratch arrays shared with other grids of the same shape.
    """

    free: np.ndarray
    resolution_m: float
    cost_factor: np.ndarray | None = None
    move_mask: np.ndarray | None = None
    workspace: SearchWorkspace | None = None
    _mask: np.ndarray = field(init=False, repr=False)
    _cost: np.ndarray = field(init=False, repr=False)
    _moves: dict[int, tuple[tuple[int, float], ...]] = field(init=False, repr=False, default_factory=dict)
    _strides: tuple[int, int] = field(init=False, repr=False)
    _offsets: np.ndarray = field(init=False, repr=False)
    _lengths: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        padded_shape = tuple(int(s) + 2 for s in self.free.shape)
        _, sy, sz = padded_shape
        self._strides = (sy * sz, sz)
        size = int(np.prod(padded_shape))
        if self.workspace is None:
            self.workspace = SearchWorkspace(size)
        elif self.workspace.size != size:
            raise ValueError(f"workspace is for {self.workspace.size} cells, the padded grid has {size}")
        if self.move_mask is None:
            self._mask = _move_masks(np.pad(self.free, 1, constant_values=False)).ravel()
        elif self.move_mask.shape != (size,):
            raise ValueError(f"move_mask must have shape ({size},) (the padded grid, flat), got {self.move_mask.shape}")
        else:
            self._mask = self.move_mask
        if self.cost_factor is None:
            self._cost = self.workspace.unit_cost  # shared, never written: grids rebuilt often skip a full allocation
        else:
            if np.any(self.cost_factor < 1.0):
                raise ValueError("cost_factor must be >= 1 everywhere (else the heuristic is not admissible)")
            cost = np.ones(padded_shape)
            cost[1:-1, 1:-1, 1:-1] = self.cost_factor
            self._cost = cost.ravel()
        self._offsets = NEIGHBOUR_OFFSETS @ np.array([self._strides[0], self._strides[1], 1], dtype=np.int64)
        self._lengths = np.linalg.norm(NEIGHBOUR_OFFSETS, axis=1) * self.resolution_m

    @functools.cached_property
    def _python_tables(self) -> tuple[list[int], list[float], tuple[list[int], ...]]:
        """Masks, costs and padded coordinates as lists, for the reference search only (built on first use)."""
        grids = np.meshgrid(*(np.arange(s) for s in np.add(self.free.shape, 2)), indexing="ij")
        return self._mask.tolist(), self._cost.tolist(), tuple(g.ravel().tolist() for g in grids)

    def flat(self, cell: tuple[int, int, int]) -> int:
        """Flat index in the padded grid of an unpadded cell (i, j, k)."""
        return (cell[0] + 1) * self._strides[0] + (cell[1] + 1) * self._strides[1] + cell[2] + 1

    def cell(self, flat: int) -> tuple[int, int, int]:
        """Unpadded cell (i, j, k) of a flat padded index."""
        i, rest = divmod(flat, self._strides[0])
        j, k = divmod(rest, self._strides[1])
        return i - 1, j - 1, k - 1

    def _moves_of(self, mask: int) -> tuple[tuple[int, float], ...]:
        moves = self._moves.get(mask)
        if moves is None:
            moves = tuple((int(self._offsets[b]), float(self._lengths[b])) for b in range(26) if mask >> b & 1)
            self._moves[mask] = moves
        return moves

    def search(
        self,
        start: tuple[int, int, int],
        goal: tuple[int, int, int],
        *,
        max_expansions: int = 200_000,
        blocked: set[int] | frozenset[int] | np.ndarray = frozenset(),
        heuristic_weight: float = 1.0,
    ) -> tuple[list[tuple[int, int, int]] | None, float, int]:
        """Path from `start` to `goal` as a list of cells (optimal at weight 1); see `search_cells`."""
        cells, cost, expansions = self.search_cells(
            start, goal, max_expansions=max_expansions, blocked=blocked, heuristic_weight=heuristic_weight
        )
        if cells is None:
            return None, cost, expansions
        return [(int(a), int(b), int(c)) for a, b, c in cells.tolist()], cost, expansions

    def search_cells(
        self,
        start: tuple[int, int, int],
        goal: tuple[int, int, int],
        *,
        max_expansions: int = 200_000,
        blocked: set[int] | frozenset[int] | np.ndarray = frozenset(),
        heuristic_weight: float = 1.0,
    ) -> tuple[np.ndarray | None, float, int]:
        """Path from `start` to `goal` (unpadded cells), by the compiled kernel.

        Optimal at `heuristic_weight` 1; above it, its cost is at most that many times the optimum.

        Args:
            start: start cell; must be free.
            goal: goal cell; must be free.
            max_expansions: give up after expanding this many cells.
            blocked: flat padded indices treated as occupied for this search only (a set or an int array).
            heuristic_weight: w >= 1; above 1 weighted A* (path cost <= w x optimal, see the module doc).

        Returns:
            (cells (P, 3) int64 from start to goal or None, path cost [m], expansions made); the same
            as `reference_search` (the same path: ties are broken alike).
        """
        _check_weight(heuristic_weight)
        if not (self.free[start] and self.free[goal]):
            return None, math.inf, 0
        s, g = self.flat(start), self.flat(goal)
        if isinstance(blocked, np.ndarray):
            blocked_flat = blocked.astype(np.int64, copy=False).ravel()
        else:
            blocked_flat = np.fromiter(blocked, dtype=np.int64, count=len(blocked))
        if np.any(blocked_flat == g):
            return None, math.inf, 0
        assert self.workspace is not None  # set in __post_init__
        workspace = self.workspace
        stamp = workspace.next_stamp()
        # Imported here: numba loads only in the process that searches (the planner's), not in every importer.
        from gcs.planning.astar_compiled import astar_kernel

        flat_path, cost, expansions = astar_kernel(
            self._mask, self._cost, self._offsets, self._lengths, self._strides[0], self._strides[1], s, g,
            max_expansions, blocked_flat, float(self.resolution_m), workspace.best, workspace.parent, workspace.seen,
            workspace.closed, stamp,
            float(heuristic_weight),
        )  # fmt: skip
        if flat_path.size == 0:
            return None, math.inf, int(expansions)
        i, rest = np.divmod(flat_path, self._strides[0])
        j, k = np.divmod(rest, self._strides[1])
        return np.stack([i, j, k], axis=1) - 1, float(cost), int(expansions)

    def reference_search(
        self,
        start: tuple[int, int, int],
        goal: tuple[int, int, int],
        *,
        max_expansions: int = 200_000,
        blocked: set[int] | frozenset[int] = frozenset(),
        heuristic_weight: float = 1.0,
    ) -> tuple[list[tuple[int, int, int]] | None, float, int]:
        """The same search in plain Python (heapq): the reference `search` is tested against.

        Args and returns as `search` (`blocked` a set of flat padded indices).
        """
        _check_weight(heuristic_weight)
        w = float(heuristic_weight)
        if not (self.free[start] and self.free[goal]):
            return None, math.inf, 0
        s, g = self.flat(start), self.flat(goal)
        if g in blocked:
            return None, math.inf, 0
        res = self.resolution_m
        # Goal coordinates in the padded grid; the heuristic is inlined below for speed.
        gi, gj, gk = goal[0] + 1, goal[1] + 1, goal[2] + 1
        mask, cost, (ci, cj, ck) = self._python_tables
        moves_of = self._moves_of
        c3, c2 = (_SQRT3 - _SQRT2) * res, (_SQRT2 - 1.0) * res
        h0 = octile_distance(start, goal) * res
        best, parent, closed = self._reference_tables(s, blocked)
        heap = [(w * h0, h0, s)]
        push, pop = heapq.heappush, heapq.heappop
        expansions = 0
        while heap:
            _, _, node = pop(heap)
            if closed[node]:
                continue
            if node == g:
                return self._unwind(parent, g), best[g], expansions
            closed[node] = 1
            expansions += 1
            if expansions > max_expansions:
                break
            g_node = best[node]
            c_node = 0.5 * cost[node]
            for offset, length in moves_of(mask[node]):
                nxt = node + offset
                if closed[nxt]:
                    continue
                tentative = g_node + length * (c_node + 0.5 * cost[nxt])
                if tentative < best[nxt]:
                    best[nxt] = tentative
                    parent[nxt] = node
                    i, j, k = ci[nxt], cj[nxt], ck[nxt]
                    a = i - gi if i > gi else gi - i
                    b = j - gj if j > gj else gj - j
                    c = k - gk if k > gk else gk - k
                    if a < b:
                        a, b = b, a
                    if b < c:
                        b, c = c, b
                        if a < b:
                            a, b = b, a
                    h = c3 * c + c2 * b + res * a
                    push(heap, (tentative + w * h, h, nxt))
        return None, math.inf, expansions

    def _reference_tables(
        self, start: int, blocked: set[int] | frozenset[int]
    ) -> tuple[list[float], list[int], bytearray]:
        """Cost so far, parent and closed flag of every flat padded cell at the start of `reference_search`."""
        size = len(self._python_tables[1])
        best = [math.inf] * size
        parent = [-1] * size
        closed = bytearray(size)
        for cell in blocked:
            if 0 <= cell < size:
                closed[cell] = 1
        closed[start] = 0  # the start is never blocked
        best[start] = 0.0
        return best, parent, closed

    def _unwind(self, parent: list[int], goal: int) -> list[tuple[int, int, int]]:
        path = []
        node = goal
        while node != -1:
            path.append(self.cell(node))
            node = parent[node]
        return path[::-1]
