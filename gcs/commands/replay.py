"""`gcs replay`: a recorded session in the browser 3D view (timeline, play/pause, speed, jumps to events)."""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

from gcs.recording.timeline import load_timeline


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", type=Path, help="a session recording (.mcap; a file cut off by a crash works)")
    parser.add_argument("--host", default="127.0.0.1", help="bind address (default: %(default)s)")
    parser.add_argument("--port", type=int, default=8090, help="viser port (moves up if busy; default: %(default)s)")


def run(args: argparse.Namespace) -> int:
    from gcs.ui.replay import ReplayUi  # viser only for this command

    timeline = load_timeline(str(args.session))
    ui = ReplayUi(timeline, host=args.host, port=args.port)
    print(f"gcs replay: {args.session} ({timeline.end_s - timeline.start_s:.1f} s, {len(timeline.registry)} agents, "
          f"{len(timeline.events)} events)", flush=True)
    if timeline.notice:
        print(f"  {timeline.notice}", flush=True)
    print(f"  3D view (browser): {ui.url}", flush=True)
    print("  Ctrl-C stops the replay.", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        while True:
            time.sleep(1.0)
    ui.stop()
    return 0
