"""`gcs import-ulog`: a PX4 ULog converted to the flight-log CSV the gap tool reads.

The thrust is calibrated with one constant hover thrust per flight (the steady hover of the flight,
or --hover-thrust, or MPC_THR_HOVER; never PX4's adapting estimate), see
`gcs.recording.ulog_import`; the whole log is written, take-off and landing included, unless
--airborne-only.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.flightlog import write_flight_log
from gcs.recording.ulog_import import import_ulog


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("ulog", type=Path, help="PX4 .ulg file")
    parser.add_argument("--csv", type=Path, required=True, help="output flight-log CSV (sidecar JSON beside it)")
    parser.add_argument("--mass", type=float, required=True, help="vehicle mass [kg] (ULogs do not record it)")
    parser.add_argument(
        "--hover-thrust", type=float,
        help="normalised hover thrust (0..1) from outside the flight (a bench test) to calibrate the thrust with "
        "instead of this flight's steady hover; keeps a thrust scale observable",
    )
    parser.add_argument(
        "--airborne-only", action="store_true", help="keep only the longest airborne span (PX4's land detector)"
    )


def run(args: argparse.Namespace) -> int:
    result = import_ulog(args.ulog, mass_kg=args.mass, hover_thrust=args.hover_thrust, airborne_only=args.airborne_only)
    path = write_flight_log(args.csv, result.log)
    log = result.log
    print(f"{args.ulog}: {len(log)} samples over {log.t[-1]:.1f} s (PX4 {log.meta['px4_version']})")
    for note in result.notes:
        print(f"  {note}")
    print(f"wrote {path} and {path.with_suffix('.json')}")
    return 0
