"""The parameters of the `pipeline` planner (configs/planners/pipeline.yaml); see `gcs.planning.pipeline`."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from gcs.planning.config import NonNegativeFloat, PlannerConfig, PositiveFloat
from gcs.planning.sensing_config import SensingConfig


class PipelineConfig(PlannerConfig):
    """Parameters of the `pipeline` planner (configs/planners/pipeline.yaml)."""

    planner: Literal["pipeline"] = "pipeline"
    resolution_m: PositiveFloat = 0.2
    safety_margin_m: NonNegativeFloat = 0.25
    """Obstacle inflation beyond the largest agent radius [m]; covers half a cell diagonal and tracking error."""
    min_altitude_m: NonNegativeFloat = 0.3
    clearance_weight: NonNegativeFloat = 0.0
    """Extra cost per metre of path at zero clearance beyond the inflation [-] (A* clearance cost)."""
    clearance_reference_m: PositiveFloat = 0.6
    """Clearance beyond the inflation [m] from which moves cost only their length."""
    max_speed_m_s: PositiveFloat = 2.0
    max_acceleration_m_s2: PositiveFloat = 3.0
    time_factor: Annotated[float, Field(ge=1.0, allow_inf_nan=False)] = 1.3
    """Stretch of the trapezoid time allocation of the back-end [-]."""
    corridor_growth_m: NonNegativeFloat = 1.0
    max_expansions: int = Field(default=150_000, gt=0)
    heuristic_weight: Annotated[float, Field(ge=1.0, allow_inf_nan=False)] = 1.2
    """A* heuristic weight w [-]: 1 is optimal A*; w > 1 weighted A* (cost <= w x optimal, far fewer expansions).
    1.2 meets the replan-time target (benchmarks/planning.py); keep configs/planners/pipeline.yaml the same."""
    goal_tolerance_m: PositiveFloat = 0.2
    stray_threshold_m: PositiveFloat = 1.0
    """Replan from the measured state when the agent is this far from its reference [m]."""
    inter_agent_margin_m: NonNegativeFloat = 0.3
    """Added to r_i + r_j in the trajectory conflict check [m]."""
    conflict_horizon_s: PositiveFloat = 4.0
    conflict_dt_s: PositiveFloat = 0.1
    retime_factors: tuple[PositiveFloat, ...] = (1.5, 2.2)
    yield_window_s: NonNegativeFloat = 1.0
    """Within this time ahead [s] an agent also avoids higher-id agents (they cannot dodge at once)."""
    detour: bool = True
    retry_interval_s: PositiveFloat = 1.0
    """How often agents in NO_PATH or stopped retry [s]."""
    map: Literal["world", "sensed"] = "world"
    """What agents plan on: the known world, or each agent's log-odds map of what its sensor saw."""
    sensing: SensingConfig = SensingConfig()
    """The sensor and map of `map: sensed` (the map's voxels are the planning cells, `resolution_m`)."""

    @model_validator(mode="after")
    def _sensed_needs_no_clearance_field(self) -> PipelineConfig:
        if self.map == "sensed" and self.clearance_weight > 0.0:
            raise ValueError("clearance_weight > 0 needs map: world (a sensed map has no distance field); set it to 0")
        return self
