"""REST routes of the identification manoeuvres: list them, start one on an agent or a selection.

A start goes through the one command path (`OperatorCommand(Command.MANOEUVRE)` -> Station.execute):
200 with per-agent results, 409 when no selected agent hovers, 422 for an invalid body, an unknown
manoeuvre or parameter, or a path outside the geofence or through an obstacle (with the reason).
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends
from pydantic import BaseModel, ConfigDict, Field

from gcs.agents.state_machine import Command
from gcs.api.context import Context
from gcs.station.commands import OperatorCommand
from gcs.station.manoeuvres import FACTORIES, ManoeuvreRequest, manoeuvre_parameters

ManoeuvreName = Literal["hover", "steps", "thrust_chirp", "attitude_chirp", "circle", "ground", "stacked"]
Finite = Annotated[float, Field(allow_inf_nan=False)]
ParamValue = Finite | list[Finite]


class ManoeuvreBody(BaseModel):
    """An identification manoeuvre of gcs.identification.manoeuvres, flown from each agent's hover point."""

    model_config = ConfigDict(extra="forbid")

    name: ManoeuvreName = Field(description="hover, steps, thrust_chirp, attitude_chirp, circle, ground, stacked")
    params: dict[str, ParamValue] = Field(
        default_factory=dict, description="keyword parameters, e.g. {\"speed_m_s\": 1.0, \"radius_m\": 0.8}",
        max_length=16,
    )


class SwarmManoeuvreBody(ManoeuvreBody):
    agents: list[int] | None = Field(
        default=None, description="agent ids (the stacked pair: lower, upper); null for every agent"
    )


class ManoeuvreInfo(BaseModel):
    name: str
    params: dict[str, Any] = Field(description="parameter -> default (null: required)")


class ActiveManoeuvre(BaseModel):
    name: str
    agents: list[int]
    start_s: float
    end_s: float


class ManoeuvresResponse(BaseModel):
    available: list[ManoeuvreInfo]
    active: list[ActiveManoeuvre]


def build_manoeuvre_router(
    context: Callable[..., Coroutine[Any, Any, Context]], require_token: Callable[..., Coroutine[Any, Any, None]],
    run: Callable[[Context, OperatorCommand], Coroutine[Any, Any, Any]], errors: dict[int | str, dict[str, Any]],
) -> APIRouter:
    """The manoeuvre routes (included in the /api router); the callables are rest's dependencies and runner."""
    router = APIRouter(tags=["manoeuvres"])
    control = [Depends(require_token)]
    ctx_dependency = Depends(context)

    @router.get("/manoeuvres")
    async def list_manoeuvres(ctx: Context = ctx_dependency) -> ManoeuvresResponse:
        """The manoeuvres the server can fly with their parameters, and those being flown."""
        available = [ManoeuvreInfo(name=name, params=_json_defaults(manoeuvre_parameters(name))) for name in FACTORIES]
        ids = ctx.station.registry.ids
        active = [
            ActiveManoeuvre(name=r.manoeuvre.name, agents=[ids[int(i)] for i in r.rows], start_s=r.start_s,
                            end_s=r.end_s)
            for r in ctx.station.manoeuvres.runs
        ]
        return ManoeuvresResponse(available=available, active=active)

    @router.post("/agents/{agent_id}/manoeuvre", dependencies=control, responses=errors)
    async def agent_manoeuvre(agent_id: int, body: ManoeuvreBody, ctx: Context = ctx_dependency) -> Any:
        """Fly an identification manoeuvre on one hovering agent; it hovers again at the end."""
        return await run(ctx, _command(ctx, (agent_id,), body))

    @router.post("/swarm/manoeuvre", dependencies=control, responses=errors)
    async def swarm_manoeuvre(body: SwarmManoeuvreBody, ctx: Context = ctx_dependency) -> Any:
        """Fly a manoeuvre on the selected hovering agents (each from its own hover point; stacked: a pair)."""
        agents = None if body.agents is None else tuple(body.agents)
        return await run(ctx, _command(ctx, agents, body))

    return router


def _command(ctx: Context, agents: tuple[int, ...] | None, body: ManoeuvreBody) -> OperatorCommand:
    return OperatorCommand(
        Command.MANOEUVRE, agents, received_at_s=ctx.clock(), manoeuvre=ManoeuvreRequest(body.name, dict(body.params))
    )


def _json_defaults(params: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}

