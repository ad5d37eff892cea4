"""`gcs scenario run <scenario.yaml>`: a full scenario headless, faster than real time.

Writes `<name>_metrics.json` (per agent: reached goal, time to goal, path length, minimum
clearance, minimum inter-agent distance, collisions; planner call times) and
`<name>_top_view.png` into `--out`, and prints a one-line summary per agent.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gcs.headless.scenario import run_scenario
from gcs.headless.scenario_file import available_scenarios, load_scenario
from gcs.headless.scenario_report import compute_metrics, write_report

DEFAULT_OUT_DIR = Path("runs/scenarios")
_PROGRESS_EVERY_S = 10.0
"""Simulated time between progress lines [s]."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="scenario_command", required=True, metavar="ACTION")
    run = sub.add_parser("run", help="run a scenario and write its metrics JSON and top-view PNG")
    run.add_argument("scenario", help=f"scenario file or name ({', '.join(available_scenarios())})")
    run.add_argument("--out", type=Path, default=DEFAULT_OUT_DIR, help=f"output folder (default {DEFAULT_OUT_DIR})")
    run.add_argument("--quiet", action="store_true", help="no progress lines")
    sub.add_parser("list", help="list the shipped scenarios")


def run(args: argparse.Namespace) -> int:
    if args.scenario_command == "list":
        for name in available_scenarios():
            print(name)
        return 0
    spec = load_scenario(args.scenario)
    next_report = [0.0]

    def progress(t: float) -> None:
        if not args.quiet and t >= next_report[0]:
            print(f"  t = {t:6.1f} s / {spec.duration_s:.0f} s", file=sys.stderr)
            next_report[0] += _PROGRESS_EVERY_S

    result = run_scenario(spec, progress=progress)
    metrics_path, image_path = write_report(result, args.out)
    metrics = compute_metrics(result)
    for agent in metrics["per_agent"]:
        time_text = "-" if agent["time_to_goal_s"] is None else f"{agent['time_to_goal_s']:.1f} s"
        print(
            f"agent {agent['agent']}: {agent['final_status']:<8} reached={agent['reached_goal']!s:<5} "
            f"t={time_text:>8} path={agent['path_length_m']:.1f} m "
            f"clearance={agent['min_obstacle_clearance_m']:.2f} m collisions={agent['collisions']}"
        )
    summary = {k: metrics[k] for k in ("all_reached", "total_collisions", "simulated_s", "wall_s")}
    print(json.dumps(summary))
    print(f"wrote {metrics_path} and {image_path}")
    return 0
