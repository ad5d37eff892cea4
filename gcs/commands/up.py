"""`gcs up`: the operator server (REST API + viser 3D view) on localhost, default demo without arguments."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys
from typing import Any

from gcs.app.context import ServerContext
from gcs.app.settings import DEFAULT_SERVER_CONFIG, load_server_settings
from gcs.physical.agents import PhysicalAgents


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        default=DEFAULT_SERVER_CONFIG,
        help="server config: a name in configs/server/ or a YAML path (default: %(default)s, the forest demo)",
    )
    parser.add_argument("--world", help="world config name or path (configs/worlds/)")
    parser.add_argument("--physical", type=int, metavar="N", help="number of physical agents (emulated PX4 drones)")
    parser.add_argument(
        "--simulated-only",
        action="store_true",
        help="fly the physical agents as simulated stand-ins (no MAVLink, no emulator, no mocap)",
    )
    parser.add_argument("--virtual", type=int, metavar="N", help="number of virtual agents")
    parser.add_argument("--vehicle", help="vehicle config of every agent (configs/vehicles/)")
    parser.add_argument("--planner", help="planner name (pipeline, olfati_saber, ...; direct = obstacle-blind test)")
    parser.add_argument("--controller", help="controller name (rpt, pd, geometric, bounded)")
    parser.add_argument("--host", help="bind address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, dest="rest_port", help="REST API port (0: any free port)")
    parser.add_argument("--ui-port", type=int, dest="viser_port", help="viser UI port (moves up if busy)")
    parser.add_argument("--token", help="bearer token for control actions (default: generated and printed)")
    parser.add_argument("--no-ui", action="store_true", help="REST API only, no viser view")
    parser.add_argument("--seed", type=int, help="seed of the simulator and planners")
    parser.add_argument("--no-record", action="store_true", help="do not record the session (default: record)")
    parser.add_argument("--record", metavar="PATH", help="record into this .mcap file instead of sessions/<UTC>.mcap")
    parser.add_argument("--sessions", metavar="DIR", help="folder of the session recordings (default: sessions)")


def overrides_from(args: argparse.Namespace) -> dict[str, Any]:
    """Settings fields given on the command line."""
    overrides: dict[str, Any] = {}
    for name in ("world", "planner", "controller", "host", "rest_port", "viser_port", "token", "seed"):
        value = getattr(args, name, None)
        if value is not None:
            overrides[name] = value
    if args.no_ui:
        overrides["ui"] = False
    recording = {
        key: value
        for key, value in (("enabled", False if args.no_record else None), ("path", args.record),
                           ("folder", args.sessions))
        if value is not None
    }
    if recording:
        base = load_server_settings(args.config).recording.model_dump()
        overrides["recording"] = {**base, **recording}
    simulated_only = getattr(args, "simulated_only", False)
    if args.physical is not None or args.virtual is not None or args.vehicle is not None or simulated_only:
        file_settings = load_server_settings(args.config)
        swarm = file_settings.swarm
        vehicle = args.vehicle or swarm[0].vehicle
        physical = args.physical if args.physical is not None else sum(g.count for g in swarm if g.kind == "physical")
        virtual = args.virtual if args.virtual is not None else sum(g.count for g in swarm if g.kind == "virtual")
        backend = next((g.backend for g in swarm if g.kind == "physical"), "mavlink")
        backend = "sim" if simulated_only else backend
        groups = [{"count": physical, "kind": "physical", "vehicle": vehicle, "backend": backend}] if physical else []
        groups += [{"count": virtual, "kind": "virtual", "vehicle": vehicle}] if virtual else []
        if not groups:
            raise ValueError("the swarm needs at least one agent (--physical or --virtual > 0)")
        overrides["swarm"] = groups
    return overrides


def announce(ctx: ServerContext) -> None:
    station = ctx.station
    registry = station.registry
    physical = int(registry.physical.sum())
    rig = ctx.assembly.physical
    kind = "physical stand-ins" if rig is None else "physical"
    print(
        f"gcs up: {registry.count} agents ({physical} {kind}, {registry.count - physical} virtual) "
        f"in world {station.world.name!r}, planner {station.planner_name}, controller {station.controller_name}",
        flush=True,
    )
    if rig is not None:
        print(f"  physical agents:   {_physical_summary(rig)}", flush=True)
    if "ui" in ctx.urls:
        print(f"  3D view (browser): {ctx.urls['ui']}", flush=True)
    print(f"  REST API:          {ctx.urls.get('rest', '?')}   (OpenAPI docs: {ctx.urls.get('docs', '?')})", flush=True)
    print(f"  control token:     {ctx.token}", flush=True)
    print(f"  recording:         {ctx.urls.get('recording', 'off (--no-record)')}", flush=True)
    rest = ctx.urls.get("rest", "")
    print(f"  example: curl -X POST -H 'Authorization: Bearer {ctx.token}' {rest}/swarm/arm", flush=True)
    print("  Ctrl-C stops the server (every agent's motors are commanded off first).", flush=True)


def _physical_summary(physical: PhysicalAgents) -> str:
    link = physical.link
    urls = ", ".join(c.url if c.local_port is None else f"{c.url.rsplit(':', 1)[0]}:{c.local_port}"
                     for c in link.connections)  # fmt: skip
    ids = ", ".join(f"{a.system_id}={a.rigid_body}" for a in physical.agents)
    text = f"MAVLink {urls} (system id=rigid body: {ids}); mocap {physical.settings.mocap.backend}"
    rig = physical.rig
    if rig is not None:
        host = f"child process pid {rig.pid}" if rig.pid is not None else "threads of this process"
        text += f"; PX4 emulator ({physical.settings.emulator.vehicle}) in {host}"
    return text + f"; ready in {physical.started_in_s:.1f} s"


def run(args: argparse.Namespace) -> int:
    from gcs.app.server import serve  # heavy imports (viser, uvicorn) only for this command

    settings = load_server_settings(args.config, **overrides_from(args))
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(serve(settings, on_ready=announce))
    print("gcs up: stopped", file=sys.stderr)
    return 0
