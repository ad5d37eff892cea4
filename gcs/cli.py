"""The `gcs` command line: one sub-command per job, each implemented in `gcs.commands.<name>`."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from gcs.config_files import ConfigError

# Sub-command name -> module in gcs.commands exposing `add_arguments(parser)` and `run(args) -> int`.
COMMANDS = {
    "up": "Start the operator server: REST API and browser 3D view (default: 3 emulated PX4 + 3 virtual agents).",
    "sim": "Fly a headless simulation and write a flight log CSV and a tracking plot.",
    "sitl": "Run PX4-compatible emulated vehicles on MAVLink/UDP (like PX4 SITL).",
    "import-ulog": "Convert a PX4 ULog to a flight-log CSV (DESIGN §8) for the gap tool.",
    "export": "Write one agent of a recorded session (.mcap) as a flight-log CSV for the gap tool.",
    "replay": "Replay a recorded session (.mcap) in the browser 3D view: timeline, play/pause, speed, events.",
    "rerun": "Re-fly a recorded session's operator commands with another planner or controller; compare metrics.",
    "recover": "Rewrite a session recording cut off by a crash as a complete MCAP, reporting what was kept.",
    "gap": "Sim-to-real gap: which unmodelled effect separates flight logs from the simulator, and where.",
    "vehicle": "Vehicle modelling: rotor constants from bench data, twin from the gap tool's effects, HTML report.",
    "scenario": "Run a full scenario (world, agents, planner, controller) headless; metrics JSON and top-view PNG.",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gcs", description="Mixed-reality ground control station for quadrotor swarms."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        module = importlib.import_module(f"gcs.commands.{name.replace('-', '_')}")
        command_parser = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(command_parser)
        command_parser.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._module.run(args))
    except ConfigError as error:
        print(f"gcs {args.command}: {error}", file=sys.stderr)
        return 2
    except ValueError as error:
        print(f"gcs {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
