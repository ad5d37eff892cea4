"""Pydantic request and response bodies of the REST API (the edge of the system, STYLE 7)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

Finite = Annotated[float, Field(allow_inf_nan=False)]
Point = tuple[Finite, Finite, Finite]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Selection(_Body):
    """Which agents a swarm command is for."""

    agents: list[int] | None = Field(default=None, description="agent ids; null or absent for every agent")


class GoalBody(_Body):
    """Goal of one agent."""

    position_m: Point = Field(description="goal [m; ENU world] (x east, y north, z up)")


class SwarmGoalBody(Selection):
    """Goal for several agents: a grid of `spacing_m` centred at `position_m` (one agent: the point itself)."""

    position_m: Point = Field(description="centre of the goal formation [m; ENU world]")
    spacing_m: Annotated[float, Field(gt=0.0, le=50.0)] | None = Field(
        default=None, description="formation spacing [m]; null for the server default"
    )


class NameBody(_Body):
    """A planner or controller name."""

    name: str = Field(min_length=1, max_length=64)


class AgentStatus(BaseModel):
    """One agent now."""

    id: int
    name: str
    kind: str = Field(description="physical or virtual")
    stand_in: bool = Field(description="a simulated stand-in for a physical drone")
    vehicle: str
    backend: str
    state: str = Field(description="flight state: disarmed, armed, taking_off, hovering, mission, landing, ...")
    position_m: Point
    velocity_m_s: Point
    speed_m_s: float
    yaw_rad: float
    goal_m: Point | None
    reference_m: Point
    tracking_error_m: float
    on_ground: bool
    link_ok: bool
    motors_off: bool
    motors_off_at_s: float | None = Field(description="server monotonic time [s] of the last motors-off command")
    collision_radius_m: float
    colliding: bool
    obstacle_clearance_m: float | None
    plan_status: str
    status_reason: str | None = Field(
        default=None, description="why the agent is not flying normally (link lost, mocap dropout: holding, ...)"
    )


class AgentsResponse(BaseModel):
    time_s: float = Field(description="station time [s] (physics steps x dt)")
    server_time_s: float = Field(description="server monotonic clock [s]")
    agents: list[AgentStatus]


class Outcome(BaseModel):
    id: int
    accepted: bool
    state: str
    reason: str | None = None
    goal_m: Point | None = None


class CommandResponse(BaseModel):
    """Result of a command: per-agent outcomes. HTTP 200 when at least one agent accepted."""

    command: str
    ok: bool = Field(description="every selected agent accepted")
    accepted: list[int]
    results: list[Outcome]
    message: str
    received_at_s: float
    executed_at_s: float


class ErrorResponse(BaseModel):
    detail: str
    reason: str
    results: list[Outcome] = Field(default_factory=list)


class SelectionResponse(BaseModel):
    current: str
    available: list[str]


class ObstacleModel(BaseModel):
    kind: str
    center_m: Point
    radius_m: float | None = None
    half_size_m: Point | None = None
    yaw_rad: float | None = None
    z_min_m: float | None = None
    z_max_m: float | None = None


class WorldResponse(BaseModel):
    name: str
    description: str
    bounds_min_m: Point
    bounds_max_m: Point
    geofence_kind: str
    geofence_vertices_xy_m: list[tuple[float, float]]
    geofence_z_m: tuple[float, float]
    start_region: tuple[Point, Point] | None
    goal_region: tuple[Point, Point] | None
    obstacles: list[ObstacleModel]
