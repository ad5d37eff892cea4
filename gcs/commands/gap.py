"""`gcs gap diagnose`: which unmodelled effect separates the logs from our simulator, where, and how much.

    gcs gap diagnose FIT.csv [FIT.csv ...] --holdout HOLD.csv [...] [--vehicle nuswarm]
        [--json out.json] [--report out.html] [--write-vehicle out.yaml]

CSVs whose sidecars share a "flight" value are agents of one flight (neighbours for
downwash); other CSVs are flights of their own. PX4 ULogs (`.ulg`, with --mass) and MCAP
sessions (`.mcap`, every agent or those given with --agent) are converted on the fly.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import yaml

from gcs.flightlog import FlightLog
from gcs.sim2real.diagnose import Diagnosis, NoAnalysableFlightError, diagnose
from gcs.sim2real.inputs import group_flights, load_analysable
from gcs.vehicle import VehicleConfig, load_vehicle


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="gap_command", required=True, metavar="ACTION")
    p = sub.add_parser("diagnose", help="fit, select and score the effects of DESIGN §7 on flight logs")
    p.add_argument("fit", nargs="+", type=Path, help="flight-log CSVs to fit on (DESIGN §8)")
    p.add_argument("--holdout", nargs="+", type=Path, required=True, help="flight-log CSVs to score on")
    p.add_argument(
        "--vehicle",
        help="vehicle config (name or path): its motor lag, rotor drag and inflow loss "
        "are part of the nominal model; needed for --write-vehicle",
    )
    p.add_argument("--mass", type=float, help="vehicle mass [kg] for PX4 ULog inputs (.ulg), which do not record it")
    p.add_argument(
        "--agent", action="append", help="agent id to take from MCAP session inputs (repeatable; default: every agent)"
    )
    p.add_argument("--json", type=Path, help="write the diagnosis as JSON here")
    p.add_argument("--report", type=Path, help="write an HTML report with plots here")
    p.add_argument("--write-vehicle", type=Path, help="write --vehicle with the fitted effects to this YAML")
    p.add_argument(
        "--closed-loop",
        action="store_true",
        help="fly the held-out logs' sp_* references with the "
        "simulator, nominal and fitted, and report the position gap to the log (needs --vehicle)",
    )
    p.add_argument("--controller", default="rpt", help="controller for --closed-loop (default rpt)")
    p.add_argument("--controller-config", help="controller config name or path for --closed-loop")
    p.add_argument("--window", type=float, default=0.25, help="Savitzky-Golay window [s] (default 0.25)")
    p.add_argument("--alpha", type=float, default=0.01, help="family-wise test level per step (default 0.01)")


def run(args: argparse.Namespace) -> int:
    needs_vehicle = (("closed_loop", "the model to simulate"), ("write_vehicle", "the config to add the effects to"))
    for flag, needs in needs_vehicle:
        if getattr(args, flag) and not args.vehicle:
            print(f"gcs gap diagnose: --{flag.replace('_', '-')} needs --vehicle ({needs})", file=sys.stderr)
            return 2
    vehicle = load_vehicle(args.vehicle) if args.vehicle else None
    fit_logs, fit_skipped = load_analysable(args.fit, "fit", mass_kg=args.mass, agents=args.agent)
    hold_logs, hold_skipped = load_analysable(args.holdout, "holdout", mass_kg=args.mass, agents=args.agent)
    fit, holdout = group_flights(fit_logs), group_flights(hold_logs)
    try:
        result = diagnose(
            fit, holdout, vehicle=vehicle, window_s=args.window, alpha=args.alpha,
            unanalysed=[*fit_skipped, *hold_skipped],
        )
    except NoAnalysableFlightError as nothing:
        return _nothing_to_analyse(args, nothing)
    document = result.to_json()
    if args.closed_loop and vehicle is not None:
        document["closed_loop"] = _closed_loop(args, holdout, vehicle, result)
    print(result.conclusion())
    _print_summary(document)
    _write_outputs(args, document, result, vehicle)
    return 0


def _closed_loop(
    args: argparse.Namespace, holdout: list[list[FlightLog]], vehicle: VehicleConfig, result: Diagnosis
) -> dict[str, Any]:
    """The held-out flights' references flown by the simulator, nominal and fitted (`--closed-loop`)."""
    from gcs.sim2real.closed_loop import closed_loop_gap

    gap = closed_loop_gap(
        [log for group in holdout for log in group],
        vehicle,
        result.effects_config(),
        controller=args.controller,
        controller_config=args.controller_config,
    )
    if "before" in gap:
        print(f"  closed-loop position gap: {gap['before']:.4f} -> {gap['after']:.4f} m")
    return gap


def _print_summary(document: dict[str, Any]) -> None:
    """The selected effects with intervals, alternatives, unobservable effects, the gap, and what was left out."""
    for entry in document["selected"]:
        values = ", ".join(f"{k}={v:.4g} [{entry['intervals'][k][0]:.4g}, {entry['intervals'][k][1]:.4g}]"
                           for k, v in entry["params"].items())
        print(f"  {entry['effect']}: {values}")
    for entry in document["alternatives"]:
        values = ", ".join(f"{k}={v:.4g}" for k, v in entry["params"].items())
        print(f"  alternative to {entry['instead_of']}: {entry['effect']} ({values}), held-out improvement "
              f"{entry['holdout_improvement']:.3f}; to separate them: {entry['separating_manoeuvre']}")
    for entry in document["observability"]:
        if entry["status"] in ("unobservable", "absorbed"):
            print(f"  {entry['statement']}")
    gap = document["gap"]
    print(
        f"  held-out residual RMS {gap['holdout']['before']:.4f} -> {gap['holdout']['after']:.4f} m/s^2 "
        f"(noise floor {gap['noise_floor']:.4f})"
    )
    for horizon, values in document["prediction"].items():
        print(f"  open-loop position error at {horizon}: {values['before']:.4f} -> {values['after']:.4f} m")
    for entry in document["localization"][:3]:
        print(f"  where: {entry['statement']}")
    for record in document["files"]:
        left_out = "; ".join(f"{e['rule']} {e['seconds']:.1f} s" for e in record["exclusions"]
                             if e["rule"] != "stale_rows")
        if left_out:
            print(f"  {record['source']}: left out {left_out}")
        for warning in record["warnings"]:
            print(f"  {record['source']}: warning: {warning}")
    for entry in document["unanalysed"]:
        print(f"  not analysed ({entry['role']}): {entry['reason']}")


def _write_outputs(
    args: argparse.Namespace, document: dict[str, Any], result: Diagnosis, vehicle: VehicleConfig | None
) -> None:
    """The JSON, the HTML report and the vehicle config with the fitted effects, where asked for."""
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(document, indent=2) + "\n")
    if args.report:
        from gcs.sim2real.report import write_report

        write_report(args.report, result)
    if args.write_vehicle and vehicle is not None:
        fitted = result.with_vehicle(vehicle)
        args.write_vehicle.parent.mkdir(parents=True, exist_ok=True)
        header = f"# {vehicle.name} with the effects fitted by `gcs gap diagnose` ({result.conclusion()})\n"
        args.write_vehicle.write_text(header + yaml.safe_dump(fitted.model_dump(mode="json"), sort_keys=False))


def _nothing_to_analyse(args: argparse.Namespace, nothing: NoAnalysableFlightError) -> int:
    """Well-formed logs without a flight to analyse: a result (exit 0) that says so, not an error."""
    document = nothing.to_json()
    print(document["conclusion"])
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(document, indent=2) + "\n")
    if args.report:
        from gcs.sim2real.report import write_empty_report

        write_empty_report(args.report, document)
    for flag in ("write_vehicle", "closed_loop"):
        if getattr(args, flag):
            print(f"  --{flag.replace('_', '-')}: nothing written, there is no fitted model")
    return 0
