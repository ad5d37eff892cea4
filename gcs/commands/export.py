"""`gcs export`: one agent of a recorded session as a flight-log CSV for the gap tool."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.flightlog import write_flight_log
from gcs.recording.export import export_agent
from gcs.recording.reader import read_session


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", type=Path, help="session .mcap file")
    parser.add_argument("--agent", required=True, help="agent id")
    parser.add_argument("--csv", type=Path, required=True, help="output flight-log CSV (sidecar JSON beside it)")


def run(args: argparse.Namespace) -> int:
    session = read_session(args.session)
    if not session.complete:
        print(f"{args.session}: the file was cut off ({session.error}); exporting what could be read")
    log = export_agent(session, args.agent)
    path = write_flight_log(args.csv, log)
    print(f"agent {args.agent}: {len(log)} samples over {log.t[-1] - log.t[0]:.1f} s -> {path}")
    return 0
