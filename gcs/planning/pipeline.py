"""The Gestelt planner pipeline (DESIGN §4): A* -> shortcut -> safe flight corridor -> minimum-jerk back-end.

Per agent that needs a plan (new goal, collision ahead on its trajectory, strayed from its
reference, or retrying after NO_PATH / a stop): A* on the inflated grid (with a clearance
cost), shortcutting, one free box per straight piece, and a minimum-jerk trajectory fitted
inside the boxes and the speed/acceleration limits (`gcs.planning.backend`). Every agent's
latest trajectory is *broadcast* in a `TrajectoryBank`; a new trajectory is checked against
the others' in time (EGO-Swarm style, Zhou et al. 2021: sampled positions at the same
instants, conflict below r_i + r_j + margin).

Priorities (decentralised, by agent id): a moving agent yields to moving agents with a
lower id and to every stationary agent (reached, idle, inactive, static, holding); lower
ids ignore the moving higher ids, which replan around them. A conflict is resolved by
re-timing (flying slower delays the arrival at the conflict), then by a local detour (the
other agent's predicted positions around the conflict become blocked cells for one A*
search), else the agent brakes to a stop and retries at the next update.

Unreachable goals give NO_PATH with a hold (never a straight line through an obstacle);
goals inside an obstacle or outside the geofence give REJECTED with the reason.

What the agents plan on (`map`): `world`, the inflated grid of the whole known world, shared by
all; or `sensed` (Gestelt, DESIGN §5), each agent's own grid of what its simulated range sensor
has seen of the world, sensed from its current pose at every update before any replan
(`gcs.planning.sensed_grids`; unknown space is free). A trajectory through a cell that a newly
sensed obstacle blocked is invalid and replanned like one with a conflict ahead. The goal checks
stay against the world: a goal inside an obstacle is rejected before anything has sensed it.
Physical agents sense the same way from the poses that mocap or MAVLink put into their state.

Bounded work per update (`set_update_budget`, used by the server's planner process): the
agents that need a replan are taken most urgent first — a conflict ahead on the current
trajectory (invalid path), then a new goal, then strayed from the reference, then retries
(after NO_PATH, a stop or a slowed plan) — and, within a class, the longest waiting first.
A replan starts only while the update's elapsed wall time plus the recent mean replan time
fits the budget (the first always runs, so every update makes progress); the others keep
their current trajectory and are queued for the next update with their urgency. Agents
whose plan is still valid are not replanned. Without a budget (the default, and in the
headless scenario runner, which must be deterministic) every agent that needs it is replanned.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from gcs.planning.backend import BackendLimits, braking, fit_in_corridor
from gcs.planning.base import Planner, PlanningInput, PlanStatus, PlanUpdate
from gcs.planning.grid import PlanningGrid
from gcs.planning.pipeline_config import PipelineConfig
from gcs.planning.pipeline_search import AgentSearch
from gcs.planning.pipeline_sensing import PipelineSensing
from gcs.planning.sensed_grids import SensedGrids
from gcs.planning.trajectory import Polynomial, TrajectoryBank
from gcs.types import TrajectorySample
from gcs.virtual_world.goals import goal_rejection
from gcs.virtual_world.world import World

_GOAL_CHANGE_M = 1e-6
"""Goal moves smaller than this [m] are not a new goal."""
_URGENCY_CONFLICT, _URGENCY_NEW_GOAL, _URGENCY_STRAYED, _URGENCY_RETRY, _NOT_NEEDED = range(5)
"""Replan urgency classes, most urgent first (see the module doc)."""
_REPLAN_ESTIMATE_WEIGHT = 0.2
"""Weight of the newest replan in the running mean replan time used by the budget [-]."""
_QUEUED = "queued for replanning (planning budget)"
_CULL_SLACK_M2 = 1e-9
"""Rounding allowance of the swept-box cull in the conflict check [m^2]."""
_HELD_POINT_M = 0.01
"""Positions of a stationary agent closer than this [m] block as one point (keep-out cells)."""


TIMING_HISTORY = 100_000
"""Replan and sensing timings kept [-]: a scenario keeps all of them, a server running for days the latest."""

_STOPPED = "stopped"


class PipelinePlanner(Planner):
    """Gestelt-style planning pipeline for N agents with decentralised, priority-based avoidance.

    Args:
        world: the virtual world.
        config: validated parameters.
        count: number of agents N.
        seed: seed of the sensor noise (`map: sensed`); otherwise unused (the pipeline is deterministic).
    """

    name = "pipeline"

    def __init__(self, world: World, config: PipelineConfig, *, count: int, seed: int = 0) -> None:
        self.world = world
        self.config = config
        self.count = count
        self._search: AgentSearch | None = None
        self._inflation_m = -1.0
        self.sensing_durations_s: deque[float] = deque(maxlen=TIMING_HISTORY)
        """Wall-clock time of the latest sensing + map updates (`map: sensed`, all agents at once) [s]."""
        self._sensing = None if config.map == "world" else (
            PipelineSensing(config, count, np.random.default_rng(seed), self.sensing_durations_s))  # fmt: skip
        self._bank: TrajectoryBank | None = None
        self._horizon_cache: tuple[np.ndarray, np.ndarray] | None = None
        """This update's horizon times (T,) [s] and planned positions (T, N, 3) [m] (see `_conflicts`)."""
        self._status = np.full(count, PlanStatus.IDLE, dtype=np.int64)
        self._messages = [""] * count
        self._goal = np.full((count, 3), np.nan)
        self._retry_at_s = np.full(count, np.inf)
        self._speedup_at_s = np.full(count, np.inf)
        self._time_s = 0.0
        self.replan_durations_s: deque[float] = deque(maxlen=TIMING_HISTORY)
        """Wall-clock time of the latest single-agent replans [s] (for benchmarks)."""
        self.replan_cpu_s: deque[float] = deque(maxlen=TIMING_HISTORY)
        """CPU time of the planning thread in the latest single-agent replans [s] (for benchmarks)."""
        self.update_budget_s: float | None = None
        """Wall-time budget of one update [s] (None: replan every agent that needs it)."""
        self._queued = np.full(count, _NOT_NEEDED, dtype=np.int64)
        self._waiting_since_s = np.full(count, np.inf)
        self._replan_estimate_s = 0.0
        self.deferred_replans = 0
        """Replans postponed to a later update by the budget (for the health report and tests)."""
        # Compile A* (or load it from numba's disk cache) now, in the process that owns the planner,
        # so the first replan in a loop does not pay for it. Imported here so that only that process loads numba.
        from gcs.planning.astar_compiled import warm_up

        self.compile_s = warm_up() + (0.0 if self._sensing is None else self._sensing.warm_up())
        """Time the kernel warm-up took at construction [s] (JIT compile, or loading the cached code)."""

    # -- grid and limits ------------------------------------------------------------------------------
    def prepare(self, radius_m: np.ndarray) -> None:
        """Build the planning grid (and `map: sensed`'s maps) for these radii now, not in the first update."""
        self._ensure_search(np.asarray(radius_m, dtype=float))

    def _ensure_search(self, radius: np.ndarray) -> AgentSearch:
        inflation = float(np.max(radius)) + self.config.safety_margin_m
        if self._search is None or inflation > self._inflation_m + 1e-9:
            grid = PlanningGrid.build(
                self.world,
                resolution_m=self.config.resolution_m,
                inflation_m=inflation,
                min_altitude_m=self.config.min_altitude_m,
            )
            self._search = AgentSearch(
                self.world,
                grid,
                clearance_weight=self.config.clearance_weight,
                clearance_reference_m=self.config.clearance_reference_m,
                corridor_growth_m=self.config.corridor_growth_m,
                max_expansions=self.config.max_expansions,
                heuristic_weight=self.config.heuristic_weight,
            )
            self._inflation_m = inflation
            if self._sensing is not None:
                self._sensing.ensure(self.world, inflation)
        return self._search

    def _search_for(self, agent: int) -> AgentSearch:
        """The search an agent plans with: the shared world one, or its own sensed one."""
        assert self._search is not None
        return self._search if self._sensing is None else self._sensing.search(agent)

    @property
    def sensed(self) -> SensedGrids | None:
        """The agents' sensed maps and grids (`map: sensed`, after the first update), for drawing and tests."""
        return None if self._sensing is None else self._sensing.grids

    def _limits(self, radius: float, time_factor: float) -> BackendLimits:
        c = self.config
        return BackendLimits(
            max_speed_m_s=c.max_speed_m_s,
            max_acceleration_m_s2=c.max_acceleration_m_s2,
            time_factor=time_factor,
            min_clearance_m=radius,
        )

    @property
    def grid(self) -> PlanningGrid | None:
        """The planning grid of the known world (built at the first update; `sensed` has the agents' own)."""
        return None if self._search is None else self._search.grid

    # -- conflicts ------------------------------------------------------------------------------------
    def _horizon(self, time_s: float) -> np.ndarray:
        return time_s + np.arange(0.0, self.config.conflict_horizon_s, self.config.conflict_dt_s)

    def _conflicts(self, inputs: PlanningInput, stationary: np.ndarray, planned: np.ndarray) -> np.ndarray:
        """(N, N) bool: agent i's trajectory comes too close to agent j's, and i must yield to j.

        Only pairs whose swept bounding boxes over the horizon come within the pair's limit are
        compared sample by sample (a spatial cull; the others cannot come that close), so the cost
        grows with the number of nearby pairs rather than N^2 T. The planned positions over the
        horizon are kept for this update's candidate checks (`_candidate_conflicts`).
        """
        assert self._bank is not None
        times = self._horizon(inputs.time_s)
        positions = planned[None] if times.size == 0 else self._bank.positions(times)  # (T, N, 3)
        self._horizon_cache = (times, positions)
        reach = inputs.radius[:, None] + inputs.radius[None, :] + self.config.inter_agent_margin_m
        low, high = positions.min(axis=0), positions.max(axis=0)  # (N, 3) swept boxes [m]
        box_gap = np.maximum(0.0, np.maximum(low[None, :, :] - high[:, None, :], low[:, None, :] - high[None, :, :]))
        near = np.einsum("ijk,ijk->ij", box_gap, box_gap) <= np.square(reach) + _CULL_SLACK_M2
        np.fill_diagonal(near, False)
        first, second = np.nonzero(near)
        result = np.zeros((self.count, self.count), dtype=bool)
        if first.size == 0:
            return result
        difference = positions[:, first] - positions[:, second]  # (T, P, 3)
        gap = np.einsum("tpk,tpk->tp", difference, difference)  # squared distances [m^2]
        limit = np.square(reach[first, second])
        yields = (second < first) | stationary[second]
        soon = (times - inputs.time_s < self.config.yield_window_s)[:, None]
        close = (gap < limit) & (yields[None] | soon)
        result[first, second] = np.any(close[1:], axis=0) & ~(gap[0] < limit)
        return result

    def _horizon_positions(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Horizon times (T,) [s] and all planned positions (T, N, 3) [m], kept up to date within an update."""
        assert self._bank is not None
        if self._horizon_cache is None or self._horizon_cache[0][0] != time_s:
            times = self._horizon(time_s)
            self._horizon_cache = (times, self._bank.positions(times))
        return self._horizon_cache

    def _broadcast(self, agent: int, polynomial: Polynomial) -> None:
        """Publish one agent's new trajectory (the bank, and this update's horizon positions)."""
        assert self._bank is not None
        self._bank.set(agent, polynomial)
        if self._horizon_cache is not None:
            times, positions = self._horizon_cache
            positions[:, agent] = polynomial.sample(times)[0]

    def _candidate_conflicts(
        self, agent: int, polynomial: Polynomial, inputs: PlanningInput, stationary: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Agents (K,) the candidate conflicts with and the times [s] (K,) of the first conflict."""
        times, others = self._horizon_positions(inputs.time_s)  # (T,), (T, N, 3)
        own = polynomial.sample(times)[0]  # (T, 3)
        difference = others - own[:, None, :]
        gap = np.einsum("tnk,tnk->tn", difference, difference)  # squared distances [m^2], (T, N)
        limit = np.square(inputs.radius[agent] + inputs.radius + self.config.inter_agent_margin_m)
        index = np.arange(self.count)
        relevant = ((index < agent) | stationary) & (index != agent)
        soon = (times - inputs.time_s < self.config.yield_window_s)[:, None] & (index != agent)
        close = (gap < limit) & (relevant | soon) & ~(gap[0] < limit)
        hit = np.flatnonzero(np.any(close, axis=0))
        first = times[np.argmax(close[:, hit], axis=0)] if hit.size else np.zeros(0)
        return hit, first

    # -- planning one agent ---------------------------------------------------------------------------
    def _plan_agent(self, agent: int, inputs: PlanningInput, start: list[np.ndarray], stationary: np.ndarray) -> None:
        """Plan one agent from `start` (p, v, a) around the obstacles and the other agents (see the module doc)."""
        search, radius = self._search_for(agent), float(inputs.radius[agent])
        p, v, a = start
        walled, keep_out, blocked = self._keep_outs(agent, inputs, stationary, search, p)
        goal = self._goal[agent]
        factors = (self.config.time_factor, *(self.config.time_factor * f for f in self.config.retime_factors))
        outcome = search.plan(p, v, a, inputs.time_s, goal, self._limits(radius, factors[0]), blocked)
        if outcome.polynomial is None:
            message = outcome.message
            if outcome.goal_blocked:
                occupants = self._goal_occupants(search, goal, walled, keep_out, inputs)
                message = f"goal slot occupied by agent(s) {', '.join(str(int(j)) for j in occupants)}"
            self._stop(agent, inputs, start, outcome.status, message)
            return
        candidate = outcome.polynomial
        hit, when = self._candidate_conflicts(agent, candidate, inputs, stationary)
        if hit.size and np.any(stationary[hit]) and blocked.size:
            # A* went round the holding agents, but the shortcut corridor (static obstacles only) may cut
            # back through their keep-out; then every retry would give the same corridor, and the agent
            # would wait for ever for an agent that never moves. Keep the corridor out of them too.
            strict = search.plan(
                p, v, a, inputs.time_s, goal, self._limits(radius, factors[0]), blocked, corridor_avoids_blocked=True
            )
            if strict.polynomial is not None:
                outcome, candidate = strict, strict.polynomial
                hit, when = self._candidate_conflicts(agent, candidate, inputs, stationary)
        slowed = False
        for factor in factors[1:]:
            # Flying slower helps only against moving agents; against a holding one it merely pushes the
            # conflict past the horizon, and the full-speed retry meets it again (an agent creeping forever).
            if hit.size == 0 or outcome.corridor is None or np.any(stationary[hit]):
                break
            retimed = fit_in_corridor(
                outcome.corridor, v, a, inputs.time_s, self._limits(radius, factor), search.world, grid=search.grid
            )
            if retimed is not None:
                candidate, slowed = retimed, True
                hit, when = self._candidate_conflicts(agent, candidate, inputs, stationary)
        if hit.size and self.config.detour:
            detour = self._detour(agent, inputs, start, stationary, search, blocked, hit, when, factors[0])
            if detour is not None:
                candidate, hit, slowed = detour, np.zeros(0, dtype=np.int64), False
        if hit.size:
            names = ", ".join(str(int(j)) for j in hit)
            if np.all(stationary[hit]):  # they will not move out of the way by themselves: say so
                self._stop(agent, inputs, start, PlanStatus.NO_PATH, f"path blocked by holding agent(s) {names}")
            else:
                self._stop(agent, inputs, start, PlanStatus.TRACKING, f"waiting for agent(s) {names}")
            return
        self._broadcast(agent, candidate)
        self._status[agent] = PlanStatus.TRACKING
        self._messages[agent] = ""
        self._retry_at_s[agent] = np.inf
        # A slowed (re-timed) plan is retried at full speed once the conflict may have passed.
        self._speedup_at_s[agent] = inputs.time_s + self.config.retry_interval_s if slowed else np.inf

    def _keep_outs(
        self, agent: int, inputs: PlanningInput, stationary: np.ndarray, search: AgentSearch, position: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The stationary agents that wall `agent` in, their keep-out radii [m] and the cells they block."""
        radius = float(inputs.radius[agent])
        others = np.flatnonzero(stationary & (np.arange(self.count) != agent))
        keep_out = radius + inputs.radius[others] + self.config.inter_agent_margin_m if others.size else np.zeros(0)
        pieces = [np.zeros(0, dtype=np.int64)]
        # An agent already inside the keep-out of a holding one is let out (not walled in).
        walls = np.linalg.norm(inputs.position[others] - position, axis=1) > keep_out + search.grid.resolution_m
        walled, walled_keep_out = others[walls], keep_out[walls]
        for r in np.unique(walled_keep_out):  # one call per distinct keep-out radius (usually one)
            pieces.append(search.blocked_cells(self._held_points(walled[walled_keep_out == r], inputs), float(r)))
        return walled, walled_keep_out, np.concatenate(pieces)

    def _detour(
        self,
        agent: int,
        inputs: PlanningInput,
        start: list[np.ndarray],
        stationary: np.ndarray,
        search: AgentSearch,
        blocked: np.ndarray,
        hit: np.ndarray,
        when: np.ndarray,
        time_factor: float,
    ) -> Polynomial | None:
        """A plan round the conflicting agents' predicted positions near the conflicts, if one is free of conflicts."""
        assert self._bank is not None
        radius = float(inputs.radius[agent])
        detour_pieces = [blocked]
        for j, t_hit in zip(hit, when, strict=True):
            window = np.linspace(t_hit - 1.0, t_hit + 1.0, 9)
            predicted = self._bank.polynomial(int(j)).sample(np.maximum(window, inputs.time_s))[0]
            r = radius + float(inputs.radius[j]) + self.config.inter_agent_margin_m
            detour_pieces.append(search.blocked_cells(predicted, r))
        p, v, a = start
        detour = search.plan(
            p, v, a, inputs.time_s, self._goal[agent], self._limits(radius, time_factor), np.concatenate(detour_pieces),
            corridor_avoids_blocked=True,
        )  # fmt: skip
        if detour.polynomial is None:
            return None
        d_hit, _ = self._candidate_conflicts(agent, detour.polynomial, inputs, stationary)
        return detour.polynomial if d_hit.size == 0 else None

    def _held_points(self, agents: np.ndarray, inputs: PlanningInput) -> np.ndarray:
        """Where stationary `agents` are [m] (M, 3): measured now and their broadcast (hold or braking)
        positions over the conflict horizon, the positions the trajectory conflict check compares with."""
        _, planned = self._horizon_positions(inputs.time_s)  # (T, N, 3)
        planned = planned[:, agents]
        measured = inputs.position[agents]
        # A hold repeats one point T times: one point unless the broadcast moves (braking) or sits apart
        # from the measured position by more than _HELD_POINT_M (the blocked cells are exact per point).
        moving = np.any(np.abs(planned - planned[0]) > _HELD_POINT_M, axis=(0, 2))
        apart = np.any(np.abs(planned[0] - measured) > _HELD_POINT_M, axis=1) & ~moving
        return np.concatenate([measured, planned[0, apart], planned[:, moving].reshape(-1, 3)])

    def _goal_occupants(
        self, search: AgentSearch, goal: np.ndarray, agents: np.ndarray, keep_out: np.ndarray, inputs: PlanningInput
    ) -> np.ndarray:
        """The stationary `agents` whose keep-out (radii `keep_out` [m]) covers the goal's cell."""
        goal_cell = search.flat_of(search.grid.index_of(goal[None])[0])
        hit = [
            int(j)
            for j, r in zip(agents, keep_out, strict=True)
            if goal_cell in search.blocked_cells(self._held_points(np.array([j]), inputs), float(r))
        ]
        return np.array(hit if hit else agents[np.argsort(np.linalg.norm(inputs.position[agents] - goal, axis=1))[:1]])

    def _stop(self, agent: int, inputs: PlanningInput, start: list[np.ndarray], status: int, message: str) -> None:
        """Hold: brake to rest from the current reference state and retry later."""
        assert self._bank is not None
        p, v, a = start
        if float(np.linalg.norm(v)) < 1e-3:
            self._broadcast(agent, Polynomial.hold(p, inputs.time_s))
        else:
            self._broadcast(agent, braking(p, v, a, inputs.time_s, self.config.max_acceleration_m_s2))
        self._status[agent] = status
        self._messages[agent] = message or _STOPPED
        self._retry_at_s[agent] = inputs.time_s + self.config.retry_interval_s
        self._speedup_at_s[agent] = np.inf

    def _hold(self, agent: int, position: np.ndarray, time_s: float, status: int, message: str) -> None:
        assert self._bank is not None
        self._broadcast(agent, Polynomial.hold(position, time_s))
        self._status[agent] = status
        self._messages[agent] = message
        self._retry_at_s[agent] = np.inf

    # -- the Planner interface ------------------------------------------------------------------------
    def set_update_budget(self, budget_s: float | None) -> None:
        """Bound the wall time of one update to about `budget_s` [s] (None: no bound); see the module doc."""
        if budget_s is not None and not budget_s > 0.0:
            raise ValueError(f"the update budget must be > 0 s (or None), got {budget_s}")
        self.update_budget_s = budget_s

    def update(self, inputs: PlanningInput) -> PlanUpdate:
        """Validate new goals, detect invalidated trajectories and replan those agents (see module doc)."""
        update_began = time.perf_counter()
        inputs.check_count(self.count)
        t = float(inputs.time_s)
        self._time_s = t
        if self._bank is None:
            self._bank = TrajectoryBank(inputs.position, t)
            self._bank.yaw = np.asarray(inputs.yaw, dtype=float).copy()
        self._ensure_search(inputs.radius)
        sensing = self._sensing
        newly_blocked = np.zeros(0, dtype=np.int64) if sensing is None else sensing.sense(self.world, inputs)
        self._horizon_cache = None  # filled by the conflict check below, after the goal and status changes
        controlled = inputs.controlled
        reference = self._bank.sample(t)
        end_time = self._bank.end_time_s()
        stray = np.linalg.norm(inputs.position - reference.position, axis=1) > self.config.stray_threshold_m
        triage = [
            self._triage(i, inputs, reference, bool(controlled[i]), bool(stray[i]), float(end_time[i]))
            for i in range(self.count)
        ]
        need = np.array([n for n, _, _ in triage], dtype=bool)
        urgency = np.array([u for _, u, _ in triage], dtype=np.int64)
        replanned = np.array([r for _, _, r in triage], dtype=bool)
        # Stopped agents (braking, waiting to retry) hold too: everyone avoids them.
        stationary = (
            ~controlled
            | np.isin(self._status, [PlanStatus.IDLE, PlanStatus.REACHED, PlanStatus.NO_PATH, PlanStatus.REJECTED])
            | np.isfinite(self._retry_at_s)
        )
        moving = controlled & (self._status == PlanStatus.TRACKING) & ~np.isfinite(self._retry_at_s)
        conflict = moving & np.any(self._conflicts(inputs, stationary, reference.position), axis=1)
        if sensing is not None:
            conflict |= moving & sensing.invalidated(newly_blocked, self._bank, t, end_time)
        need |= conflict
        urgency[conflict] = _URGENCY_CONFLICT
        order = self._replan_order(need, urgency, controlled, replanned, t)
        self._replan_in_order(order, urgency, inputs, reference, stray, stationary, replanned, update_began)
        return PlanUpdate(status=self._status.copy(), messages=tuple(self._messages), replanned=replanned)

    def _triage(
        self, i: int, inputs: PlanningInput, reference: TrajectorySample, controlled: bool, strayed: bool, end_s: float
    ) -> tuple[bool, int, bool]:
        """Agent i at this update: (needs a replan, its urgency class, its trajectory changed already)."""
        goal = np.asarray(inputs.goal[i], dtype=float)
        if not controlled or not np.all(np.isfinite(goal)):
            return False, _NOT_NEEDED, self._release(i, inputs, reference, controlled)
        if not np.all(np.isfinite(self._goal[i])) or np.linalg.norm(goal - self._goal[i]) > _GOAL_CHANGE_M:
            self._goal[i] = goal
            reason = goal_rejection(self.world, goal, float(inputs.radius[i]))
            if reason is None:
                return True, _URGENCY_NEW_GOAL, False
            self._stop(i, inputs, self._start(i, reference, inputs, False), PlanStatus.REJECTED, reason)
            self._retry_at_s[i] = np.inf
            return False, _NOT_NEEDED, True
        status, t = self._status[i], float(inputs.time_s)
        if status == PlanStatus.REJECTED:
            return False, _NOT_NEEDED, False
        if np.isfinite(self._retry_at_s[i]):
            return bool(t >= self._retry_at_s[i]), _URGENCY_RETRY, False
        if status != PlanStatus.TRACKING:
            return False, _NOT_NEEDED, False
        need = strayed or bool(t >= self._speedup_at_s[i])
        urgency = _URGENCY_STRAYED if strayed else _URGENCY_RETRY
        tolerance = self.config.goal_tolerance_m
        if not need and t >= end_s and np.linalg.norm(inputs.position[i] - goal) <= tolerance:
            self._status[i] = PlanStatus.REACHED
        elif not need and t >= end_s and np.linalg.norm(reference.position[i] - goal) > tolerance:
            need, urgency = True, _URGENCY_RETRY  # the trajectory ended short of the goal: retry
        return need, urgency, False

    def _release(self, i: int, inputs: PlanningInput, reference: TrajectorySample, controlled: bool) -> bool:
        """Agent i has no goal or is not the planner's: hold it (or stop it there); whether its trajectory changed."""
        was_idle = self._status[i] == PlanStatus.IDLE and not np.any(np.isfinite(self._goal[i]))
        self._goal[i] = np.nan
        if not controlled:
            self._hold(i, inputs.position[i], float(inputs.time_s), PlanStatus.IDLE, "not controlled by the planner")
        elif not was_idle:
            self._stop(i, inputs, self._start(i, reference, inputs, False), PlanStatus.IDLE, "no goal")
            self._retry_at_s[i] = np.inf
        return not was_idle

    def _replan_order(
        self, need: np.ndarray, urgency: np.ndarray, controlled: np.ndarray, replanned: np.ndarray, time_s: float
    ) -> np.ndarray:
        """The agents to replan, most urgent first and, within a class, the longest waiting first.

        Agents queued by earlier updates (still controlled, with the same goal) join, in the more urgent
        of their two classes; `urgency` is updated in place.
        """
        has_goal = np.all(np.isfinite(self._goal), axis=1)
        queued = (self._queued < _NOT_NEEDED) & controlled & has_goal & ~replanned
        queued &= self._status != PlanStatus.REJECTED
        need |= queued
        urgency[:] = np.where(queued, np.minimum(urgency, self._queued), np.where(need, urgency, _NOT_NEEDED))
        self._waiting_since_s = np.where(need, np.minimum(self._waiting_since_s, time_s), np.inf)
        order = np.flatnonzero(need)
        return order[np.lexsort((self._waiting_since_s[order], urgency[order]))]

    def _replan_in_order(
        self,
        order: np.ndarray,
        urgency: np.ndarray,
        inputs: PlanningInput,
        reference: TrajectorySample,
        stray: np.ndarray,
        stationary: np.ndarray,
        replanned: np.ndarray,
        update_began_s: float,
    ) -> None:
        """Replan the agents of `order` while the update budget lasts, the rest queued for the next update."""
        budget = self.update_budget_s
        self._queued[:] = _NOT_NEEDED
        for rank, agent in enumerate(order.tolist()):
            elapsed = time.perf_counter() - update_began_s
            if budget is not None and rank > 0 and elapsed + self._replan_estimate_s > budget:
                self._defer(order[rank:], urgency)
                return
            began, began_cpu = time.perf_counter(), time.thread_time()
            self._plan_agent(agent, inputs, self._start(agent, reference, inputs, bool(stray[agent])), stationary)
            took = time.perf_counter() - began
            self.replan_durations_s.append(took)
            self.replan_cpu_s.append(time.thread_time() - began_cpu)
            weight = _REPLAN_ESTIMATE_WEIGHT if self._replan_estimate_s > 0.0 else 1.0
            self._replan_estimate_s += weight * (took - self._replan_estimate_s)
            self._waiting_since_s[agent] = np.inf
            replanned[agent] = True
            stationary[agent] = self._status[agent] != PlanStatus.TRACKING or np.isfinite(self._retry_at_s[agent])

    def _defer(self, agents: np.ndarray, urgency: np.ndarray) -> None:
        """Queue agents for the next update; they keep their trajectory (a REACHED one is no longer reached)."""
        self._queued[agents] = urgency[agents]
        self.deferred_replans += int(agents.size)
        for agent in agents.tolist():
            if self._status[agent] == PlanStatus.REACHED:
                self._status[agent] = PlanStatus.IDLE
            if not self._messages[agent]:
                self._messages[agent] = _QUEUED

    @staticmethod
    def _start(agent: int, reference: TrajectorySample, inputs: PlanningInput, strayed: bool) -> list[np.ndarray]:
        """Start state of a replan: the current reference (continuity), or the measured state if strayed."""
        if strayed:
            return [inputs.position[agent].copy(), inputs.velocity[agent].copy(), np.zeros(3)]
        return [reference.position[agent], reference.velocity[agent], reference.acceleration[agent]]

    def sample(self, time_s: float) -> TrajectorySample:
        """References of all agents at `time_s` [s], arrays (N, 3) / (N,), one vectorized evaluation."""
        if self._bank is None:
            raise RuntimeError("call update() before sample(): the planner has not seen the agents yet")
        return self._bank.sample(time_s)

    def sample_times(self, times_s: np.ndarray) -> TrajectorySample:
        """References of all agents at times (T,) [s], arrays (T, N, ...), one vectorized evaluation."""
        if self._bank is None:
            raise RuntimeError("call update() before sample(): the planner has not seen the agents yet")
        return self._bank.sample_times(times_s)

    def previews(self, count: int, horizon_s: float = 5.0, points: int = 50) -> tuple[np.ndarray, ...]:
        """Planned positions (points, 3) [m] of agents 0..count-1 from the last update on, one evaluation."""
        if self._bank is None:
            return tuple(np.zeros((0, 3)) for _ in range(count))
        positions = self._bank.positions(self._time_s + np.linspace(0.0, horizon_s, points))
        return tuple(positions[:, agent] for agent in range(count))

    def preview(self, agent: int, horizon_s: float = 5.0, points: int = 50) -> np.ndarray:
        """Planned positions (points, 3) [m] of one agent from the last update on."""
        if self._bank is None:
            return np.zeros((0, 3))
        times = self._time_s + np.linspace(0.0, horizon_s, points)
        return self._bank.positions(times)[:, agent]

    def trajectory(self, agent: int) -> Polynomial:
        """The broadcast trajectory of one agent (for tests and drawing)."""
        if self._bank is None:
            raise RuntimeError("no trajectories before the first update()")
        return self._bank.polynomial(agent)
