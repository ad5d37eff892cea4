"""`gcs rerun`: re-fly a recorded session's operator commands with another planner or controller, compare metrics."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gcs.app.rerun import compare, rerun_session
from gcs.recording.session_metrics import comparison_table


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", type=Path, help="a session recording (.mcap) with its config and commands")
    parser.add_argument("--planner", help="planner for the re-run (default: the recorded one)")
    parser.add_argument("--controller", help="controller for the re-run (default: the recorded one)")
    parser.add_argument("--record", type=Path, metavar="PATH", help="also record the re-run as a session file")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write both metric sets as JSON")


def run(args: argparse.Namespace) -> int:
    data, result = rerun_session(args.session, planner=args.planner, controller=args.controller,
                                 record_to=args.record)
    recorded, rerun = compare(data, result)
    config = data.payloads("/gcs/config")[-1]
    titles = (f"recorded:{config['planner']}/{config['controller']}",
              f"rerun:{result.settings.planner}/{result.settings.controller}")
    print(f"gcs rerun: {args.session}: {len(result.executed)} commands replayed at their recorded times, "
          f"{result.track.t[-1]:.1f} s of station time")
    for line in result.skipped:
        print(f"  skipped: {line}")
    print(comparison_table([str(i) for i in data.states().ids], recorded, rerun, titles))
    print("(* the two runs differ)")
    if args.json is not None:
        args.json.write_text(json.dumps({"recorded": recorded, "rerun": rerun, "titles": titles}, indent=2))
        print(f"metrics: {args.json}")
    return 0
