"""`gcs vehicle twin` and `gcs vehicle report` (sub-actions of `gcs vehicle`, see gcs/commands/vehicle.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.identification.twin import implied_motor_constant, twin_from_gap_file
from gcs.identification.vehicle_build import write_vehicle
from gcs.vehicle import load_vehicle


def add_actions(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("twin", help="vehicle config + the gap tool's selected effects -> twin config")
    p.add_argument("--vehicle", required=True, help="nominal vehicle config (name or path)")
    p.add_argument("--gap", type=Path, required=True, help="JSON written by `gcs gap diagnose --json`")
    p.add_argument("--name", help="twin name (default: <vehicle>_twin)")
    p.add_argument("--out", type=Path, required=True, help="twin vehicle config YAML to write")
    p.set_defaults(_action=_twin)
    r = sub.add_parser("report", help="HTML report: bench constants, effects found, held-out gap nominal vs twin")
    r.add_argument("--bench", type=Path, help="thrust-stand CSV (fitted constants with uncertainty)")
    r.add_argument("--vehicle", default="nuswarm", help="nominal vehicle config (default nuswarm)")
    r.add_argument("--flights", nargs="+", type=Path, help="flight-log CSVs to fit the effects on")
    r.add_argument("--holdout", nargs="+", type=Path, help="flight-log CSVs to score nominal and twin on")
    r.add_argument("--session", type=Path, help="recorded session (.mcap): every agent is exported and split")
    r.add_argument("--current-limit", type=float, default=5.0, help="for --bench: current limit [A]")
    r.add_argument("--out", type=Path, required=True, help="HTML file to write")
    r.set_defaults(_action=_report)


def _twin(args: argparse.Namespace) -> int:
    vehicle = load_vehicle(args.vehicle)
    twin = twin_from_gap_file(vehicle, args.gap, name=args.name)
    active = twin.effects.active()
    comments = [
        f"{twin.name}: written by `gcs vehicle twin --vehicle {args.vehicle} --gap {args.gap}`",
        f"effects from the gap tool: {', '.join(active) or 'none'}",
    ]
    for name in active:
        values = getattr(twin.effects, name).model_dump()
        comments.append(f"  {name}: {', '.join(f'{k}={v}' for k, v in values.items())}")
    if twin.effects.thrust_scale is not None:
        implied, nominal = implied_motor_constant(twin), vehicle.rotor.motor_constant
        comments.append(f"flies as if k_t = {implied:.5g} (nominal {nominal:.5g})")
    write_vehicle(args.out, twin, comments)
    for line in comments[1:]:
        print(line)
    print(f"wrote {args.out}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from gcs.identification.report_command import run_report

    return run_report(args)
