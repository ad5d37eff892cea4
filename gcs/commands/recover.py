"""`gcs recover`: rewrite a session cut off by a crash as a complete, readable MCAP."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.recording.reader import recover_session


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", type=Path, help="the damaged .mcap file (left untouched)")
    parser.add_argument("--out", type=Path, help="recovered file (default: <name>.recovered.mcap)")


def run(args: argparse.Namespace) -> int:
    output = args.out or args.session.with_suffix(".recovered.mcap")
    report = recover_session(args.session, output)
    print(report.summary())
    return 0
