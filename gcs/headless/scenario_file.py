"""Scenario files (`configs/scenarios/*.yaml`): a full headless run described as data.

A scenario names a world, a vehicle model and a count of agents, where they start and
where they go, the planner (and its config), the controller, the dynamics (our quadrotor
simulator, or an ideal point mass for planner studies), the duration and the rates.
Validated with pydantic (unknown keys are errors); errors name the file, field and reason.
Units: metres, seconds, ENU world frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.config_files import available_configs, load_yaml_model, resolve_config

SCENARIO_CONFIG_KIND = "scenarios"

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
XYZ = tuple[Finite, Finite, Finite]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Placement(_Strict):
    """Positions of the N agents: explicit points, or evenly spaced along a segment.

    Give exactly one of `points_m` (N rows) and `line_m` (two end points; N points from the
    first to the second, both ends included). For goals `offset_m` may be given instead:
    each goal is the agent's start plus this offset.
    """

    points_m: list[XYZ] | None = None
    line_m: tuple[XYZ, XYZ] | None = None
    offset_m: XYZ | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> Placement:
        given = [v is not None for v in (self.points_m, self.line_m, self.offset_m)]
        if sum(given) != 1:
            raise ValueError("give exactly one of points_m, line_m and offset_m")
        return self

    def positions(self, count: int, starts: np.ndarray | None = None) -> np.ndarray:
        """(count, 3) positions [m]; `starts` (count, 3) is needed for offset placements."""
        if self.points_m is not None:
            if len(self.points_m) != count:
                raise ValueError(f"points_m has {len(self.points_m)} rows but count is {count}")
            return np.array(self.points_m, dtype=float)
        if self.line_m is not None:
            a, b = np.array(self.line_m[0]), np.array(self.line_m[1])
            fraction = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1)
            return a + fraction[:, None] * (b - a)
        if starts is None:
            raise ValueError("offset_m placements are only allowed for goals")
        return starts + np.array(self.offset_m)


class PointMassSpec(_Strict):
    """Ideal point-mass dynamics, integrated at the physics rate (semi-implicit Euler).

    `tracking`: a = a_ref + (v_ref - v)/tau + (p_ref - p)/(4 tau^2) (a critically damped ideal
    position controller). `velocity_lag`: a = (v_ref - v)/tau, a first-order velocity loop that
    ignores the position and acceleration references (PX4 offboard velocity control as
    EPFL-flock used it). Both clipped to |a| <= max_acceleration_m_s2.
    """

    mode: Literal["tracking", "velocity_lag"] = "tracking"
    velocity_time_constant_s: Positive = 0.3
    max_acceleration_m_s2: Positive = 10.0


class RatesSpec(_Strict):
    physics_hz: Positive = 500.0
    control_hz: Positive = 50.0
    planning_hz: Positive = 10.0

    @model_validator(mode="after")
    def _ordered(self) -> RatesSpec:
        if not self.physics_hz >= self.control_hz >= self.planning_hz:
            raise ValueError("rates must satisfy physics_hz >= control_hz >= planning_hz")
        return self


class ScenarioFile(_Strict):
    """One scenario, as read from `configs/scenarios/<name>.yaml`."""

    name: str
    description: str = ""
    source: str = ""
    world: str
    """World name (configs/worlds) or path."""
    vehicle: str = "nuswarm"
    count: Annotated[int, Field(ge=1)]
    starts: Placement
    goals: Placement | None = None
    """None: no goals (planners that fly their own paths, e.g. shapes)."""
    planner: str = "pipeline"
    planner_config: str | dict[str, Any] | None = None
    """Preset name, file path, or a mapping of fields; None = configs/planners/<planner>.yaml."""
    controller: str = "rpt"
    controller_config: str | dict[str, Any] | None = None
    dynamics: Literal["quadrotor", "point_mass"] = "quadrotor"
    point_mass: PointMassSpec = PointMassSpec()
    duration_s: Positive
    rates: RatesSpec = RatesSpec()
    seed: int = 0
    goal_tolerance_m: Positive = 0.3
    """An agent counts as at its goal within this distance [m] (metrics)."""
    stop_when_all_reached: bool = True
    """End the run early once every agent is within the goal tolerance and the planner reports REACHED."""
    collision_radius_m: Positive | None = None
    """Override of the vehicle's collision radius for metrics and planning [m]."""

    @model_validator(mode="after")
    def _goals(self) -> ScenarioFile:
        if self.starts.offset_m is not None:
            raise ValueError("starts cannot be an offset_m placement")
        for label, placement in (("starts", self.starts), ("goals", self.goals)):
            if placement is not None and placement.points_m is not None and len(placement.points_m) != self.count:
                raise ValueError(f"{label}.points_m has {len(placement.points_m)} rows but count is {self.count}")
        return self

    def start_positions(self) -> np.ndarray:
        return self.starts.positions(self.count)

    def goal_positions(self) -> np.ndarray:
        """(N, 3) goals [m]; NaN rows without goals."""
        if self.goals is None:
            return np.full((self.count, 3), np.nan)
        return self.goals.positions(self.count, self.start_positions())


def load_scenario(name_or_path: str | Path) -> ScenarioFile:
    """Load a scenario by name (`forest_6_agents`) or path; errors name the file, field and reason."""
    path = resolve_config(SCENARIO_CONFIG_KIND, name_or_path)
    return load_yaml_model(ScenarioFile, path)


def available_scenarios() -> list[str]:
    return available_configs(SCENARIO_CONFIG_KIND)
