"""REST routes of the shadow twins: the live gap of each physical agent, and loading a fitted twin model.

GET /api/twins is open (a read); PUT /api/twins/fitted and DELETE /api/twins/fitted change what
is flown beside the physical agents and need the bearer token. A vehicle config that does not
load, or a selection without physical agents, is a 422 with the reason.
"""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from gcs.api.context import Context
from gcs.config_files import ConfigError
from gcs.observers.twins import FITTED, TwinSet
from gcs.vehicle import load_vehicle

Point = tuple[float, float, float]


class TwinAgent(BaseModel):
    """One physical agent and its twin in one twin set."""

    id: int
    vehicle: str = Field(description="the twin's vehicle config")
    position_m: Point = Field(description="twin position [m; ENU]")
    real_position_m: Point = Field(description="the agent's position [m; ENU]")
    gap_m: float = Field(description="|p_real - p_twin| now [m]")
    peak_gap_m: float = Field(description="largest gap since the last re-synchronisation [m]")
    since_resync_s: float = Field(description="time since the twin was last put on the agent's state [s]")
    flying: bool = Field(description="the twin flies free (False: held at the agent's state on the ground)")


class TwinSetStatus(BaseModel):
    name: str = Field(description="nominal (effects off) or fitted (a twin config)")
    agents: list[TwinAgent]


class TwinsResponse(BaseModel):
    time_s: float
    resync_interval_s: float | None = Field(description="periodic re-synchronisation in flight [s]; null: off")
    twins: list[TwinSetStatus]


class FittedTwinBody(BaseModel):
    model_config = ConfigDict(extra="forbid")

    vehicle: str = Field(min_length=1, max_length=500, description="twin vehicle config: name or path")
    agents: list[int] | None = Field(default=None, description="physical agent ids; null for every physical agent")


def twins_response(ctx: Context) -> TwinsResponse:
    station = ctx.station
    twins: TwinSet | None = ctx.twins
    sets = []
    position = station.telemetry.state.position
    for snap in twins.snapshots() if twins is not None else []:
        agents = [
            TwinAgent(
                id=station.registry.ids[int(row)],
                vehicle=snap.vehicles[k],
                position_m=_point(snap.position_m[k]),
                real_position_m=_point(position[row]),
                gap_m=float(snap.gap_m[k]),
                peak_gap_m=float(snap.peak_gap_m[k]),
                since_resync_s=float(snap.since_resync_s[k]),
                flying=bool(snap.flying[k]),
            )
            for k, row in enumerate(snap.rows)
        ]
        sets.append(TwinSetStatus(name=snap.name, agents=agents))
    interval = twins.resync_interval_s if twins is not None else None
    return TwinsResponse(time_s=station.time_s, resync_interval_s=interval, twins=sets)


def _point(values: object) -> Point:
    x, y, z = (float(v) for v in values)  # type: ignore[attr-defined]
    return (x, y, z)


def build_twin_router(context: object, require_token: object) -> APIRouter:
    """Routes under /twins (included in the /api router); `context` and `require_token` are rest's dependencies."""
    router = APIRouter(prefix="/twins", tags=["twins"])
    ctx_dependency = Depends(context)  # type: ignore[arg-type]

    @router.get("")
    async def get_twins(ctx: Context = ctx_dependency) -> TwinsResponse:
        """Every twin set (nominal, fitted) with the live gap of each physical agent to its twin."""
        return twins_response(ctx)

    @router.put("/fitted", dependencies=[Depends(require_token)])  # type: ignore[arg-type]
    async def put_fitted(body: FittedTwinBody, ctx: Context = ctx_dependency) -> TwinsResponse:
        """Fly a twin vehicle config (from `gcs vehicle twin`) beside the selected physical agents."""
        twins = ctx.twins
        if twins is None:
            raise HTTPException(422, "this server runs without shadow twins")
        registry = ctx.station.registry
        try:
            selected = registry.select(body.agents)
        except KeyError as error:
            raise HTTPException(404, str(error)) from None
        rows = [i for i in range(registry.count) if selected[i] and registry.physical[i]]
        if not rows:
            raise HTTPException(422, "fitted twins are for physical agents; the selection has none")
        try:
            config = load_vehicle(body.vehicle)
        except (ConfigError, ValueError) as error:
            raise HTTPException(422, f"cannot load the twin vehicle {body.vehicle!r}: {error}") from None
        twins.load_fitted(rows, config, ctx.station.telemetry.state)
        return twins_response(ctx)

    @router.delete("/fitted", dependencies=[Depends(require_token)])  # type: ignore[arg-type]
    async def delete_fitted(ctx: Context = ctx_dependency) -> TwinsResponse:
        """Stop flying the fitted twins."""
        if ctx.twins is not None:
            ctx.twins.drop(FITTED)
        return twins_response(ctx)

    return router
