"""Swarm collision checker: every agent against the virtual obstacles and against every other agent.

Gestelt (DESIGN §5) flags every agent that enters an obstacle's inflated volume or another
agent's safety radius; physical agents are tested against virtual obstacles and agents only.
The one implementation: the station checks its swarm with it at every control tick, the
benchmarks and tests call it too. Agent-obstacle tests use the exact analytic distance of
the World. Agent-agent clearances are pairwise: a dense (N, N) computation for small swarms,
a k-d tree (scipy.spatial.cKDTree) for large ones, with identical results; the colliding
pairs are looked for only among the agents whose clearance is negative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from gcs.virtual_world.world import OBSTACLE_KINDS, World

DENSE_PAIR_LIMIT = 64
"""Swarms up to this size [agents] use the dense pairwise computation; larger ones the k-d tree."""
_NEIGHBOURS_FOR_CLEARANCE = 8
"""Nearest neighbours queried per agent for the clearance with unequal radii [-]."""


@dataclass(frozen=True, slots=True)
class CollisionEvent:
    """One agent inside an obstacle's inflated volume, or one pair of agents closer than allowed.

    Attributes:
        kind: "obstacle" or "agent".
        agent_id: id of the agent (for "agent" events the lower-index agent of the pair).
        position_m: its position [m; ENU].
        penetration_m: how far the allowed distance is violated [m], > 0.
        time_s: time of the check [s].
        other_agent_id: the other agent of an "agent" event, else None.
        other_position_m: its position [m; ENU], else None.
        obstacle_kind: for "obstacle" events, the kind of the nearest obstacle ("cylinder", ...).
        obstacle_index: for "obstacle" events, its row in that kind's arrays.
    """

    kind: Literal["obstacle", "agent"]
    agent_id: int
    position_m: tuple[float, float, float]
    penetration_m: float
    time_s: float
    other_agent_id: int | None = None
    other_position_m: tuple[float, float, float] | None = None
    obstacle_kind: str | None = None
    obstacle_index: int | None = None


@dataclass(frozen=True, slots=True)
class SwarmCollisionReport:
    """Result of one swarm check.

    Attributes:
        events: obstacle events in agent order, then agent-pair events ordered by (i, j).
        obstacle_clearance_m: distance from each agent's sphere to the nearest inflated
            obstacle [m], negative when inside, shape (N,); +inf without obstacles.
        agent_clearance_m: for each active agent, min over the other active ones of centre
            distance minus the pair's allowed distance [m], negative when colliding, shape (N,);
            +inf for an inactive agent or without another active one.
        nearest_agent_index: index of the agent achieving agent_clearance_m, shape (N,); -1 where it is +inf.
        colliding: active agents in at least one collision, bool (N,).
    """

    events: tuple[CollisionEvent, ...]
    obstacle_clearance_m: np.ndarray
    agent_clearance_m: np.ndarray
    nearest_agent_index: np.ndarray
    colliding: np.ndarray

    @property
    def in_collision(self) -> np.ndarray:
        """Agents in at least one collision, bool (N,) (the same as `colliding`)."""
        return self.colliding


def _vector(values: np.ndarray) -> tuple[float, float, float]:
    return float(values[0]), float(values[1]), float(values[2])


def _pair_threshold(radii: np.ndarray, i: np.ndarray, j: np.ndarray, safety_distance_m: float | None) -> np.ndarray:
    if safety_distance_m is not None:
        return np.full(i.shape, float(safety_distance_m))
    return radii[i] + radii[j]


def _colliding_pairs(
    positions: np.ndarray, radii: np.ndarray, candidates: np.ndarray, safety_distance_m: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (i < j) of `candidates` closer than their allowed distance: (i, j, distance), sorted by (i, j).

    Both agents of a colliding pair have a negative agent clearance, so only those are candidates.
    """
    n = candidates.size
    if n <= DENSE_PAIR_LIMIT:
        a, b = np.triu_indices(n, k=1)
    else:
        reach = float(safety_distance_m) if safety_distance_m is not None else 2.0 * float(radii[candidates].max())
        pairs = cKDTree(positions[candidates]).query_pairs(reach, output_type="ndarray")
        a, b = np.sort(pairs, axis=1).T if pairs.size else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    i, j = candidates[a], candidates[b]
    distance = np.linalg.norm(positions[i] - positions[j], axis=1)
    hit = distance < _pair_threshold(radii, i, j, safety_distance_m)
    i, j, distance = i[hit], j[hit], distance[hit]
    order = np.lexsort((j, i))
    return i[order], j[order], distance[order]


def _dense_clearance(
    positions: np.ndarray,
    radii: np.ndarray,
    rows: np.ndarray | None,
    safety_distance_m: float | None,
    active: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact agent clearance of agents `rows` (None: all) against all others (the active ones), (R,), (R,)."""
    sources = positions if rows is None else positions[rows]
    distance = np.linalg.norm(sources[:, None, :] - positions[None, :, :], axis=-1)
    if safety_distance_m is not None:
        clearance = distance - safety_distance_m
    else:
        clearance = distance - ((radii if rows is None else radii[rows])[:, None] + radii[None, :])
    if rows is None:
        np.fill_diagonal(clearance, np.inf)
    else:
        clearance[np.arange(rows.size), rows] = np.inf
    if active is not None:  # rows is None: the whole swarm
        clearance = np.where(active[:, None] & active[None, :], clearance, np.inf)
    nearest = np.argmin(clearance, axis=1)
    best = clearance.min(axis=1)
    if active is not None:
        nearest[best == np.inf] = -1
    return best, nearest


def _agent_clearance(
    positions: np.ndarray, radii: np.ndarray, active: np.ndarray | None, safety_distance_m: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Exact min over the active j != i of (|p_i - p_j| - allowed_ij) and its argmin, for every agent.

    Inactive agents (and those without an active neighbour) get +inf and -1.
    """
    n = positions.shape[0]
    if active is not None and active.all():
        active = None
    if n <= 1:
        return np.full(n, np.inf), np.full(n, -1)
    if n <= DENSE_PAIR_LIMIT:
        return _dense_clearance(positions, radii, None, safety_distance_m, active)
    if active is not None:
        rows = np.flatnonzero(active)
        clearance, nearest = np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
        found, partner = _agent_clearance(positions[rows], radii[rows], None, safety_distance_m)
        clearance[rows], nearest[rows] = found, np.where(partner >= 0, rows[partner], -1)
        return clearance, nearest
    uniform = safety_distance_m is not None or np.all(radii == radii[0])
    k = 2 if uniform else min(n, _NEIGHBOURS_FOR_CLEARANCE + 1)
    distance, index = cKDTree(positions).query(positions, k=k)
    distance, index = distance[:, 1:], index[:, 1:]  # drop each agent itself
    if safety_distance_m is not None:
        allowed = np.full(distance.shape, float(safety_distance_m))
    else:
        allowed = radii[:, None] + radii[index]
    clearance = distance - allowed
    best = np.argmin(clearance, axis=1)
    rows = np.arange(n)
    result, nearest = clearance[rows, best], index[rows, best]
    if not uniform:
        # Agents beyond the k-th neighbour are at least distance[:, -1] away, so their clearance is
        # at least distance[:, -1] - r_i - r_max; where that could beat the best found, redo densely.
        unproven = np.flatnonzero(distance[:, -1] - radii - radii.max() < result)
        if unproven.size:
            result[unproven], nearest[unproven] = _dense_clearance(positions, radii, unproven, safety_distance_m)
    return result, nearest


def _obstacle_events(
    world: World, positions: np.ndarray, clearance: np.ndarray, agents: np.ndarray, ids: np.ndarray, time_s: float
) -> list[CollisionEvent]:
    """An event for each of `agents` (inside an inflated obstacle), naming the nearest obstacle."""
    if agents.size == 0:
        return []
    nearest = world.nearest_obstacle(positions[agents])
    return [
        CollisionEvent(
            kind="obstacle",
            agent_id=int(ids[a]),
            position_m=_vector(positions[a]),
            penetration_m=float(-clearance[a]),
            time_s=float(time_s),
            obstacle_kind=OBSTACLE_KINDS[int(nearest.kind[row])],
            obstacle_index=int(nearest.index[row]),
        )
        for row, a in enumerate(agents.tolist())
    ]


def _agent_events(
    positions: np.ndarray,
    radii: np.ndarray,
    candidates: np.ndarray,
    ids: np.ndarray,
    safety_distance_m: float | None,
    time_s: float,
) -> list[CollisionEvent]:
    """An event for each pair of agents closer than allowed, among those with a negative agent clearance."""
    if candidates.size < 2:
        return []
    i, j, distance = _colliding_pairs(positions, radii, candidates, safety_distance_m)
    penetration = _pair_threshold(radii, i, j, safety_distance_m) - distance
    return [
        CollisionEvent(
            kind="agent",
            agent_id=int(ids[a]),
            position_m=_vector(positions[a]),
            penetration_m=float(depth),
            time_s=float(time_s),
            other_agent_id=int(ids[b]),
            other_position_m=_vector(positions[b]),
        )
        for a, b, depth in zip(i, j, penetration, strict=True)
    ]


def check_swarm_collisions(
    world: World,
    positions_m: np.ndarray,
    radii_m: np.ndarray | float,
    *,
    active: np.ndarray | None = None,
    agent_ids: np.ndarray | None = None,
    safety_distance_m: float | None = None,
    obstacle_inflation_m: float = 0.0,
    time_s: float = 0.0,
) -> SwarmCollisionReport:
    """Check all N agents at once against the world's obstacles and each other (the station: every control tick).

    Args:
        world: the virtual world (exact analytic distances).
        positions_m: agent positions [m; ENU], shape (N, 3).
        radii_m: each agent's collision radius [m] (VehicleConfig.collision_radius_m), shape (N,) or scalar.
        active: (N,) bool, the agents that count; the others (and agents at a non-finite position)
            never collide and are no one's neighbour (their obstacle clearance is still reported). None: all.
        agent_ids: ids reported in events, shape (N,) int; default 0..N-1.
        safety_distance_m: centre-to-centre distance two agents must keep [m]; None: the sum
            of their radii.
        obstacle_inflation_m: extra margin around every obstacle [m].
        time_s: time stamp copied into the events [s].

    Returns:
        The events and the clearance arrays.
    """
    positions = np.asarray(positions_m, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 3 or positions.shape[0] == 0:
        raise ValueError(f"positions_m must have shape (N, 3) with N >= 1, got {positions.shape}")
    n = positions.shape[0]
    radii = np.asarray(radii_m, dtype=float)
    if radii.shape != (n,):
        radii = np.broadcast_to(radii, (n,)).copy()
    if not 0.0 <= radii.min() <= radii.max() < math.inf:  # NaN fails every comparison
        raise ValueError("radii_m must be finite and >= 0")
    counts = None if active is None else np.asarray(active, dtype=bool).reshape(n)
    if not math.isfinite(positions.sum()):  # a position not known (yet) collides with nothing
        known = np.isfinite(positions).all(axis=1)
        counts = known if counts is None else counts & known

    obstacle_clearance = world.distance(positions) - radii
    if obstacle_inflation_m:
        obstacle_clearance -= obstacle_inflation_m
    agent_clearance, nearest_agent = _agent_clearance(positions, radii, counts, safety_distance_m)
    inside = obstacle_clearance < 0.0
    if counts is not None:
        inside &= counts
    close = agent_clearance < 0.0
    colliding = inside | close
    events: list[CollisionEvent] = []
    if colliding.any():
        ids = np.arange(n) if agent_ids is None else np.asarray(agent_ids, dtype=np.int64).reshape(n)
        events += _obstacle_events(world, positions, obstacle_clearance, np.flatnonzero(inside), ids, time_s)
        events += _agent_events(positions, radii, np.flatnonzero(close), ids, safety_distance_m, time_s)
    return SwarmCollisionReport(
        events=tuple(events),
        obstacle_clearance_m=obstacle_clearance,
        agent_clearance_m=agent_clearance,
        nearest_agent_index=np.asarray(nearest_agent, dtype=np.int64),
        colliding=colliding,
    )


@dataclass(frozen=True, slots=True)
class TrackCollisions:
    """Clearances and collisions along a flown track of N agents at T instants.

    Attributes:
        obstacle_clearance_m: obstacle surface to each agent's sphere [m], negative inside, (T, N); +inf: no obstacles.
        centre_distance_m: distance between agent centres [m], (T, N, N), +inf on the diagonal.
        obstacle_entries: how often each agent entered an obstacle's inflated volume, (N,).
        agent_entries: how often agents i and j came closer than r_i + r_j, (N, N), symmetric.
    """

    obstacle_clearance_m: np.ndarray
    centre_distance_m: np.ndarray
    obstacle_entries: np.ndarray
    agent_entries: np.ndarray


def _entries(flags: np.ndarray) -> np.ndarray:
    """Number of False->True transitions along axis 0 (a True first sample counts), (T, ...) -> (...)."""
    padded = np.concatenate([np.zeros_like(flags[:1]), flags], axis=0)
    return np.sum(padded[1:] & ~padded[:-1], axis=0)


def track_collisions(world: World, positions_m: np.ndarray, radii_m: np.ndarray) -> TrackCollisions:
    """The collisions of agents flown at `positions_m` (T, N, 3) [m; ENU] with radii `radii_m` (N,) [m].

    A collision is an entry: the first sample of each run of samples inside an obstacle's
    inflated volume or another agent's sphere (r_i + r_j, centre to centre).
    """
    T, N, _ = positions_m.shape
    if world.obstacle_count:
        clearance = world.distance(positions_m.reshape(-1, 3)).reshape(T, N) - radii_m[None, :]
    else:
        clearance = np.full((T, N), np.inf)
    distance = np.linalg.norm(positions_m[:, :, None, :] - positions_m[:, None, :, :], axis=-1)
    distance[:, np.arange(N), np.arange(N)] = np.inf
    limit = radii_m[:, None] + radii_m[None, :]
    return TrackCollisions(
        obstacle_clearance_m=clearance,
        centre_distance_m=distance,
        obstacle_entries=_entries(clearance < 0.0),
        agent_entries=_entries(distance < limit[None]),
    )
