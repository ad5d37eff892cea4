"""`gcs sim`: a headless closed-loop run written as flight-log CSVs and a tracking plot."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs.config_files import available_configs
from gcs.control import available_controllers, make_controller
from gcs.control.references import available_references, make_reference
from gcs.headless.loop import FlightRecord, fly
from gcs.sim_agents import Simulator
from gcs.types import QuadState
from gcs.vehicle import VehicleParams, load_vehicle

_PROGRESS_DELAY_S = 2.0
"""A progress bar appears only for runs still going after this wall time [s]."""
DEFAULT_AGENT_SPACING_M = 4.0
GESTELT_CIRCLE = {"radius_m": 1.5, "max_acceleration_m_s2": 13.5}
"""The Gestelt circle (4.5 m/s at 3 rad/s), flown when circle/helix get no speed parameter."""
_SPEED_PARAMS = ("speed_m_s", "max_acceleration_m_s2", "angular_rate_rad_s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--vehicle", default="nuswarm", help=f"name ({', '.join(available_configs('vehicles'))}) or path"
    )
    parser.add_argument("--controller", default="rpt", choices=available_controllers())
    parser.add_argument("--controller-config", help="gains file (default configs/controllers/<controller>.yaml)")
    parser.add_argument("--reference", default="circle", choices=available_references())
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="reference parameter (repeatable), value as JSON, e.g. --param radius_m=1.5 --param centre=[0,0,1]",
    )
    parser.add_argument("--duration", type=float, default=10.0, help="flight time [s]")
    parser.add_argument("--agents", type=int, default=1, help="number of agents (each flies the reference, offset)")
    parser.add_argument("--spacing", type=float, default=DEFAULT_AGENT_SPACING_M, help="grid spacing of agents [m]")
    parser.add_argument("--rate", type=float, default=500.0, help="physics rate [Hz]")
    parser.add_argument("--control-rate", type=float, default=50.0, help="controller rate [Hz]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--nominal", action="store_true", help="ignore the vehicle's unmodelled effects")
    parser.add_argument("--out", type=Path, default=Path("runs/sim.csv"), help="flight log CSV (per agent if N > 1)")
    parser.add_argument("--plot", type=Path, help="PNG of reference vs actual (default: --out with .png)")
    parser.add_argument("--no-progress", action="store_true")


def parse_params(items: list[str]) -> dict[str, Any]:
    """`KEY=VALUE` strings to keyword arguments, values parsed as JSON (bare words stay strings)."""
    params: dict[str, Any] = {}
    for item in items:
        key, separator, text = item.partition("=")
        if not separator or not key:
            raise ValueError(f"--param {item!r}: expected KEY=VALUE")
        try:
            params[key] = json.loads(text)
        except json.JSONDecodeError:
            params[key] = text
    return params


def reference_params(name: str, items: list[str]) -> dict[str, Any]:
    """The reference's keyword arguments; circle and helix default to the Gestelt circle."""
    params = parse_params(items)
    if name in ("circle", "helix") and not any(key in params for key in _SPEED_PARAMS):
        params = {**GESTELT_CIRCLE, **params}
    return params


def agent_offsets(count: int, spacing_m: float) -> np.ndarray:
    """Offsets [m; ENU] (N, 3) on a square grid in the horizontal plane."""
    columns = math.ceil(math.sqrt(count))
    index = np.arange(count)
    return np.stack([(index % columns) * spacing_m, (index // columns) * spacing_m, np.zeros(count)], axis=1)


def run(args: argparse.Namespace) -> int:
    if args.agents < 1:
        raise ValueError(f"--agents must be at least 1, got {args.agents}")
    if args.duration <= 0:
        raise ValueError(f"--duration must be positive, got {args.duration}")
    vehicle = load_vehicle(args.vehicle)
    reference = make_reference(args.reference, **reference_params(args.reference, args.param)).for_agents(
        agent_offsets(args.agents, args.spacing)
    )
    start = reference.sample(0.0)
    params = VehicleParams.repeat(vehicle, args.agents)
    initial = QuadState.at_rest(start.position, start.yaw, rotor_speed_rad_s=params.hover_rotor_speed)
    simulator = Simulator(
        vehicle, args.agents, rate_hz=args.rate, seed=args.seed, initial_state=initial, apply_effects=not args.nominal
    )
    controller = make_controller(args.controller, simulator.params, args.controller_config)
    record = _fly_with_progress(simulator, controller, reference.sample, args)
    paths = _write_logs(record, args, vehicle.name, vehicle.mass_kg, vehicle.rotor.radius_m)
    plot_path = args.plot or args.out.with_suffix(".png")
    plot_tracking(record, plot_path, title=f"{vehicle.name} / {args.controller} / {args.reference}")
    error = record.position_error()
    print(
        f"flew {args.agents} agent(s) for {args.duration:g} s: max error {error.max():.3f} m, "
        f"RMS {math.sqrt(float(np.mean(error**2))):.3f} m"
    )
    for path in paths:
        print(f"wrote {path}")
    print(f"wrote {plot_path}")
    return 0


def _fly_with_progress(simulator: Simulator, controller: Any, reference: Any, args: argparse.Namespace) -> FlightRecord:
    from tqdm import tqdm

    with tqdm(
        total=args.duration,
        unit="sim s",
        delay=_PROGRESS_DELAY_S,
        disable=args.no_progress,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
    ) as bar:
        return fly(
            simulator, controller, reference, args.duration, control_rate_hz=args.control_rate, on_progress=bar.update
        )


def _write_logs(record: FlightRecord, args: argparse.Namespace, vehicle: str, mass: float, radius: float) -> list[Path]:
    from gcs.flightlog import write_flight_log

    paths = []
    for agent in range(record.agent_count):
        path = args.out if record.agent_count == 1 else args.out.with_name(f"{args.out.stem}_agent{agent}.csv")
        meta = {
            "mass": mass,
            "vehicle": vehicle,
            "rotor_radius": radius,
            "agent_id": str(agent),
            "controller": args.controller,
            "reference": args.reference,
            "source": "gcs sim",
        }
        paths.append(write_flight_log(path, record.flight_log(agent, meta)))
    return paths


def plot_tracking(record: FlightRecord, path: Path, *, title: str) -> None:
    """Top view, altitude and position error of every agent, reference dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (top, height, error) = plt.subplots(1, 3, figsize=(15, 4.5))
    for agent in range(record.agent_count):
        colour = f"C{agent % 10}"
        ref = record.reference.position[:, agent]
        actual = record.position[:, agent]
        top.plot(ref[:, 0], ref[:, 1], "--", color=colour, linewidth=0.8)
        top.plot(actual[:, 0], actual[:, 1], color=colour, linewidth=1.2, label=f"agent {agent}")
        height.plot(record.t, ref[:, 2], "--", color=colour, linewidth=0.8)
        height.plot(record.t, actual[:, 2], color=colour, linewidth=1.2)
        error.plot(record.t, np.linalg.norm(ref - actual, axis=1), color=colour, linewidth=1.0)
    top.set(xlabel="east x [m]", ylabel="north y [m]", title="top view (reference dashed)", aspect="equal")
    height.set(xlabel="t [s]", ylabel="z [m]", title="altitude")
    error.set(xlabel="t [s]", ylabel="|error| [m]", title="position error")
    if record.agent_count <= 10:
        top.legend(fontsize="small")
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
