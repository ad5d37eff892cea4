"""REST routes: reads open on localhost, control actions behind a bearer token (one command path).

Status codes: 200 when at least one selected agent accepted (per-agent results in the
body), 401 without the right token, 404 for an unknown agent, 409 for a transition the
state machine refuses, 422 for an invalid body or a goal outside the geofence or in an
obstacle, always with a `reason`.

The e-stop routes are the fast lane (`fast_lane`): `gcs.api.fast_lane.FastLaneApp` serves
them on uvicorn's own loop instead of the busy server loop, with the same token check.
"""

from __future__ import annotations

import math
import secrets
from collections.abc import Awaitable, Callable
from typing import Annotated, Any

from fastapi import APIRouter, Depends, FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.routing import Match, Route
from starlette.types import Scope

from gcs.agents.state_machine import Command
from gcs.api.context import Context
from gcs.api.manoeuvre_routes import build_manoeuvre_router
from gcs.api.models import (
    AgentsResponse,
    AgentStatus,
    CommandResponse,
    ErrorResponse,
    GoalBody,
    NameBody,
    ObstacleModel,
    Outcome,
    Selection,
    SelectionResponse,
    SwarmGoalBody,
    WorldResponse,
)
from gcs.api.twin_routes import build_twin_router
from gcs.station.commands import CommandResult, OperatorCommand
from gcs.station.snapshot import PLAN_LABELS, StationSnapshot, take_snapshot

_bearer = HTTPBearer(auto_error=False, description="the token printed by `gcs up`")
_STATUS = {"unknown_agent": 404, "invalid_goal": 422, "illegal_transition": 409, "bad_request": 422}
_ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorResponse, "description": "missing or wrong bearer token"},
    404: {"model": ErrorResponse, "description": "unknown agent"},
    409: {"model": ErrorResponse, "description": "illegal transition for every selected agent"},
    422: {"model": ErrorResponse, "description": "invalid body, or goal outside the geofence / in an obstacle"},
}
ACTIONS = {
    "arm": Command.ARM,
    "disarm": Command.DISARM,
    "takeoff": Command.TAKEOFF,
    "land": Command.LAND,
    "estop": Command.ESTOP,
}
FAST_LANE_ROUTES = ("agent_estop", "swarm_estop")
"""Names of the routes served without waiting for the server loop."""


async def context(request: Request) -> Context:
    # Dependencies are coroutines on purpose: FastAPI runs a plain `def` dependency in its thread pool,
    # and that hand-off (waiting for a worker and the GIL under load) dominated the e-stop latency.
    ctx: Context | None = getattr(request.app.state, "context", None)
    if ctx is None:
        raise HTTPException(503, "the server is starting")
    return ctx


ContextDependency = Annotated[Context, Depends(context)]


async def require_token(
    ctx: ContextDependency, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> None:
    if credentials is None or not secrets.compare_digest(credentials.credentials.encode(), ctx.token.encode()):
        raise HTTPException(
            401,
            "control actions need the header 'Authorization: Bearer <token>' with the token printed by gcs up",
            headers={"WWW-Authenticate": "Bearer"},
        )


def _point(values: object) -> tuple[float, float, float] | None:
    x, y, z = (float(v) for v in values)  # type: ignore[attr-defined]
    return None if math.isnan(x) else (x, y, z)


def agent_status(ctx: Context, snap: StationSnapshot, index: int) -> AgentStatus:
    info = ctx.station.registry.agents[index]
    clearance = float(snap.obstacle_clearance_m[index])
    off_at = float(snap.motors_off_at_s[index])
    position = _point(snap.position_m[index])
    velocity = _point(snap.velocity_m_s[index])
    reference = _point(snap.reference_m[index])
    assert position is not None and velocity is not None and reference is not None  # telemetry is finite
    return AgentStatus(
        id=info.agent_id,
        name=info.name,
        kind=info.kind,
        stand_in=info.stand_in,
        vehicle=info.vehicle,
        backend=info.backend,
        state=snap.state_label(index),
        position_m=position,
        velocity_m_s=velocity,
        speed_m_s=float(snap.speed_m_s[index]),
        yaw_rad=float(snap.yaw_rad[index]),
        goal_m=_point(snap.goal_m[index]),
        reference_m=reference,
        tracking_error_m=float(snap.tracking_error_m[index]),
        on_ground=bool(snap.on_ground[index]),
        link_ok=bool(snap.link_ok[index]),
        motors_off=bool(snap.motors_off[index]),
        motors_off_at_s=None if math.isnan(off_at) else off_at,
        collision_radius_m=info.collision_radius_m,
        colliding=bool(snap.colliding[index]),
        obstacle_clearance_m=clearance if math.isfinite(clearance) else None,
        plan_status=PLAN_LABELS.get(int(snap.plan_status[index]), "idle"),
        status_reason=(snap.reasons[index] or None) if index < len(snap.reasons) else None,
    )


def _respond(result: CommandResult) -> CommandResponse | JSONResponse:
    outcomes = [Outcome(id=o.agent_id, accepted=o.accepted, state=o.state, reason=o.reason, goal_m=o.goal_m)
                for o in result.outcomes]
    if result.error is not None:
        body = ErrorResponse(detail=result.message, reason=result.message, results=outcomes)
        return JSONResponse(body.model_dump(), status_code=_STATUS[result.error])
    return CommandResponse(
        command=result.command,
        ok=all(o.accepted for o in result.outcomes),
        accepted=result.accepted_ids,
        results=outcomes,
        message=result.message,
        received_at_s=result.received_at_s,
        executed_at_s=result.executed_at_s,
    )


async def _run(ctx: Context, command: OperatorCommand) -> CommandResponse | JSONResponse:
    return _respond(await ctx.dispatcher.submit(command))


def build_router() -> APIRouter:
    """All routes under /api."""
    router = APIRouter(prefix="/api")
    control = [Depends(require_token)]
    _add_agent_routes(router)
    for action, command in ACTIONS.items():
        _add_agent_action(router, action, command, control)
        _add_swarm_action(router, action, command, control)
    _add_goal_routes(router, control)

    @router.get("/world", tags=["world"])
    async def world(ctx: ContextDependency) -> WorldResponse:
        """Obstacles, bounds, geofence and start/goal regions of the virtual world."""
        return world_response(ctx)

    _add_selection_routes(
        router, "planner", "Swap the planner; agents on a mission hold until the new one has planned.", control,
        current=lambda ctx: ctx.station.planner_name, available=lambda ctx: ctx.planners(),
        select=lambda ctx, name: ctx.dispatcher.select_planner(name),
    )
    _add_selection_routes(
        router, "controller", "Swap the position controller.", control,
        current=lambda ctx: ctx.station.controller_name, available=lambda ctx: ctx.controllers(),
        select=lambda ctx, name: ctx.dispatcher.select_controller(name),
    )
    router.include_router(build_twin_router(context, require_token))
    router.include_router(build_manoeuvre_router(context, require_token, _run, _ERRORS))

    @router.get("/health", tags=["health"])
    async def health(ctx: ContextDependency) -> dict:
        """Loop rates (target and achieved), overruns, lateness, CPU use and counters."""
        return ctx.health()

    return router


def _add_agent_routes(router: APIRouter) -> None:
    @router.get("/agents", tags=["agents"])
    async def list_agents(ctx: ContextDependency) -> AgentsResponse:
        """Every agent and its state."""
        snap = take_snapshot(ctx.station)
        agents = [agent_status(ctx, snap, i) for i in range(ctx.station.registry.count)]
        return AgentsResponse(time_s=snap.time_s, server_time_s=ctx.clock(), agents=agents)

    @router.get("/agents/{agent_id}", tags=["agents"], responses={404: _ERRORS[404]})
    async def get_agent(ctx: ContextDependency, agent_id: int) -> AgentStatus:
        """One agent."""
        registry = ctx.station.registry
        if agent_id not in registry.ids:
            raise HTTPException(404, f"unknown agent {agent_id}; known agents: {registry.ids}")
        return agent_status(ctx, take_snapshot(ctx.station), registry.index_of(agent_id))


def _add_goal_routes(router: APIRouter, control: list) -> None:
    @router.post(
        "/agents/{agent_id}/goal",
        tags=["agents"],
        dependencies=control,
        responses=_ERRORS,
        response_model=CommandResponse,
    )
    async def agent_goal(ctx: ContextDependency, agent_id: int, body: GoalBody) -> CommandResponse | JSONResponse:
        """Send one agent to a goal (it must be flying: hovering, on a mission or taking off)."""
        command = OperatorCommand(Command.GOAL, (agent_id,), body.position_m, received_at_s=ctx.clock())
        return await _run(ctx, command)

    @router.post(
        "/swarm/goal", tags=["swarm"], dependencies=control, responses=_ERRORS, response_model=CommandResponse
    )
    async def swarm_goal(ctx: ContextDependency, body: SwarmGoalBody) -> CommandResponse | JSONResponse:
        """Send the selected agents (or all) to a grid of goals centred at `position_m`."""
        agents = None if body.agents is None else tuple(body.agents)
        command = OperatorCommand(Command.GOAL, agents, body.position_m, body.spacing_m, received_at_s=ctx.clock())
        return await _run(ctx, command)


def _add_selection_routes(
    router: APIRouter,
    what: str,
    summary: str,
    control: list,
    *,
    current: Callable[[Context], str],
    available: Callable[[Context], list[str]],
    select: Callable[[Context, str], Awaitable[object]],
) -> None:
    """GET and PUT /api/<what>: the current choice and the names available; swap it by name (422 if unknown)."""

    def response(ctx: Context) -> SelectionResponse:
        return SelectionResponse(current=current(ctx), available=available(ctx))

    async def get_selection(ctx: ContextDependency) -> SelectionResponse:
        return response(ctx)

    async def put_selection(ctx: ContextDependency, body: NameBody) -> SelectionResponse:
        try:
            await select(ctx, body.name)
        except ValueError as error:
            raise HTTPException(422, str(error)) from None
        return response(ctx)

    put_selection.__doc__ = summary
    router.add_api_route(
        f"/{what}", get_selection, methods=["GET"], tags=["settings"], name=f"get_{what}",
        response_model=SelectionResponse,
    )
    router.add_api_route(
        f"/{what}", put_selection, methods=["PUT"], tags=["settings"], dependencies=control, responses=_ERRORS,
        name=f"put_{what}", response_model=SelectionResponse,
    )


def _add_agent_action(router: APIRouter, action: str, command: Command, control: list) -> None:
    async def agent_action(ctx: ContextDependency, agent_id: int) -> CommandResponse | JSONResponse:
        return await _run(ctx, OperatorCommand(command, (agent_id,), received_at_s=ctx.clock()))

    agent_action.__doc__ = f"{action.capitalize()} one agent."
    router.add_api_route(
        f"/agents/{{agent_id}}/{action}", agent_action, methods=["POST"], tags=["agents"],
        dependencies=control, responses=_ERRORS, name=f"agent_{action}", response_model=CommandResponse,
    )


def _add_swarm_action(router: APIRouter, action: str, command: Command, control: list) -> None:
    async def swarm_action(ctx: ContextDependency, body: Selection | None = None) -> CommandResponse | JSONResponse:
        agents = None if body is None or body.agents is None else tuple(body.agents)
        return await _run(ctx, OperatorCommand(command, agents, received_at_s=ctx.clock()))

    swarm_action.__doc__ = f"{action.capitalize()} the selected agents (all when no body or agents is null)."
    router.add_api_route(
        f"/swarm/{action}", swarm_action, methods=["POST"], tags=["swarm"],
        dependencies=control, responses=_ERRORS, name=f"swarm_{action}", response_model=CommandResponse,
    )


def world_response(ctx: Context) -> WorldResponse:
    world = ctx.station.world
    obstacles = []
    c = world.cylinders
    for i in range(c.count):
        z0, z1 = float(c.z_min_m[i]), float(c.z_max_m[i])
        obstacles.append(ObstacleModel(
            kind="cylinder", center_m=(float(c.center_xy_m[i, 0]), float(c.center_xy_m[i, 1]), 0.5 * (z0 + z1)),
            radius_m=float(c.radius_m[i]), z_min_m=z0, z_max_m=z1,
        ))
    b = world.boxes
    for i in range(b.count):
        obstacles.append(ObstacleModel(
            kind="box", center_m=tuple(float(v) for v in b.center_m[i]),  # type: ignore[arg-type]
            half_size_m=tuple(float(v) for v in b.half_size_m[i]), yaw_rad=float(b.yaw_rad[i]),  # type: ignore[arg-type]
        ))
    s = world.spheres
    for i in range(s.count):
        obstacles.append(ObstacleModel(
            kind="sphere", center_m=tuple(float(v) for v in s.center_m[i]),  # type: ignore[arg-type]
            radius_m=float(s.radius_m[i]),
        ))

    def region(r: object) -> tuple | None:
        if r is None:
            return None
        return (tuple(float(v) for v in r.min_m), tuple(float(v) for v in r.max_m))  # type: ignore[attr-defined]

    fence = world.geofence
    return WorldResponse(
        name=world.name,
        description=world.description,
        bounds_min_m=tuple(float(v) for v in world.bounds.min_m),  # type: ignore[arg-type]
        bounds_max_m=tuple(float(v) for v in world.bounds.max_m),  # type: ignore[arg-type]
        geofence_kind=fence.kind,
        geofence_vertices_xy_m=[(float(x), float(y)) for x, y in fence.vertices_xy_m],
        geofence_z_m=(fence.z_min_m, fence.z_max_m),
        start_region=region(world.start_region),
        goal_region=region(world.goal_region),
        obstacles=obstacles,
    )


def fast_lane(app: FastAPI) -> Callable[[Scope], bool]:
    """Whether an HTTP request is for one of the `FAST_LANE_ROUTES` of `app` (path and method)."""
    routes: list[Route] = getattr(app.state, "fast_lane_routes", [])
    if len(routes) != len(FAST_LANE_ROUTES):
        raise ValueError(f"the app lacks the fast-lane routes {FAST_LANE_ROUTES} (rest.install adds them)")

    def test(scope: Scope) -> bool:
        return any(route.matches(scope)[0] == Match.FULL for route in routes)

    return test


def install(app: FastAPI) -> None:
    """Add the routes and the error handlers that put a one-line `reason` in every error body."""
    router = build_router()
    app.include_router(router)
    app.state.fast_lane_routes = [r for r in router.routes if isinstance(r, Route) and r.name in FAST_LANE_ROUTES]

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, error: HTTPException) -> JSONResponse:
        return JSONResponse(
            {"detail": error.detail, "reason": str(error.detail)}, status_code=error.status_code, headers=error.headers
        )

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, error: RequestValidationError) -> JSONResponse:
        reasons = []
        for item in error.errors():
            location = ".".join(str(part) for part in item.get("loc", ()))
            reasons.append(f"{location}: {item.get('msg', 'invalid')}")
        # Only location, message and type: the rejected input itself may not be JSON (NaN, bytes).
        detail = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")}
                  for e in error.errors()]
        return JSONResponse({"detail": detail, "reason": "; ".join(reasons) or "invalid request"}, status_code=422)
