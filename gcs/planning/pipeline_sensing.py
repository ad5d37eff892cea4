"""`map: sensed` of the `pipeline` planner: the agents' sensed grids, sensed at every update, and the trajectories
an obstacle seen only now invalidates (see `gcs.planning.sensed_grids` and the pipeline's module doc)."""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from gcs.planning.base import PlanningInput
from gcs.planning.grid import PlanningGrid
from gcs.planning.pipeline_config import PipelineConfig
from gcs.planning.pipeline_search import AgentSearch
from gcs.planning.sensed_grids import SensedGrids
from gcs.planning.trajectory import TrajectoryBank
from gcs.virtual_world.world import World


class PipelineSensing:
    """Each agent's sensed grid over the obstacle-free world (geofence, ground), built at the first `ensure`.

    Args:
        config: the pipeline's parameters (`map: sensed`).
        count: number of agents N.
        rng: the generator of the range noise.
        durations_s: where the wall time of each update's sensing of all agents is appended [s].
    """

    def __init__(self, config: PipelineConfig, count: int, rng: np.random.Generator, durations_s: deque[float]) -> None:
        self.config, self.count, self.rng, self.durations_s = config, count, rng, durations_s
        self.grids: SensedGrids | None = None

    @staticmethod
    def warm_up() -> float:
        """Compile (or load) the sensing kernels now; the time it took [s] (only the planner's process loads numba)."""
        from gcs.planning.sensed_compiled import warm_up

        return warm_up()

    def ensure(self, world: World, inflation_m: float) -> None:
        """Create the sensed grids, or re-inflate them for a larger agent."""
        if self.grids is not None:
            self.grids.set_inflation(inflation_m)
            return
        c = self.config
        known = World(bounds=world.bounds, geofence=world.geofence)  # no obstacles: those are sensed
        base = PlanningGrid.build(known, resolution_m=c.resolution_m, inflation_m=0.0, min_altitude_m=c.min_altitude_m)
        self.grids = SensedGrids(
            base, self.count, inflation_m, c.sensing.range_sensor(),
            range_noise_std_m=c.sensing.range_noise_std_m, rng=self.rng,
        )  # fmt: skip

    def search(self, agent: int) -> AgentSearch:
        """The search agent `agent` plans with, over its own sensed grid."""
        assert self.grids is not None
        c = self.config
        return self.grids.search(
            agent, corridor_growth_m=c.corridor_growth_m, max_expansions=c.max_expansions,
            heuristic_weight=c.heuristic_weight,
        )  # fmt: skip

    def sense(self, world: World, inputs: PlanningInput) -> np.ndarray:
        """Every agent senses from its pose now; the cells that became blocked (see `SensedGrids.sense`)."""
        assert self.grids is not None
        began = time.perf_counter()
        newly_blocked = self.grids.sense(world, inputs.position, inputs.yaw)
        self.durations_s.append(time.perf_counter() - began)
        return newly_blocked

    def invalidated(
        self, newly_blocked: np.ndarray, bank: TrajectoryBank, time_s: float, end_time_s: np.ndarray
    ) -> np.ndarray:
        """(N,) bool: the rest of the agent's trajectory passes a cell a newly sensed obstacle blocked."""
        if self.grids is None or newly_blocked.size == 0:
            return np.zeros(self.count, dtype=bool)
        # Samples a third of a cell apart at full speed, so no blocked cell is stepped over.
        step_s = self.config.resolution_m / (3.0 * self.config.max_speed_m_s)
        last_s = float(np.max(end_time_s)) if end_time_s.size else time_s
        times = time_s + np.arange(0.0, max(last_s - time_s, 0.0) + step_s, step_s)
        positions = bank.positions(times)  # (T, N, 3)
        relevant = times[:, None] <= end_time_s[None, :] + step_s
        return self.grids.crossed(newly_blocked, positions, relevant)
