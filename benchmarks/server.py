"""Operator server with 100 simulated agents: achieved loop rates, overruns, CPU, e-stop latency.

Starts the real server (`gcs up` in its own process: uvicorn REST + viser UI, planner in its
child process) on loopback,
flies the swarm (arm, take off, swarm goal through the forest) and measures over a window:
  - achieved physics / control / planning / UI rates and overrun fractions (from /api/health),
  - CPU use of the server process and of the planner process [% of one core],
then runs e-stop trials with the swarm taking off (motors spinning, every loop loaded):
  REST POST /api/swarm/estop -> every agent's motors commanded off (server timestamps,
  same monotonic clock), p50 / p99 over the trials.
Targets: every loop at its set rate with <= 1% overruns; e-stop p99 <= 20 ms.

Run: .venv/bin/python benchmarks/server.py [--agents 100] [--trials 100] [--window 20]
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np

TOKEN = "benchmark"
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
GCS = Path(sys.executable).with_name("gcs")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found += [int(c) for c in text]
    return found


def cpu_wait_seconds(pid: int) -> tuple[float, float]:
    """(running, waiting for a CPU) [s] summed over the threads of a process (/proc/<pid>/task/*/schedstat)."""
    run = wait = 0
    for task in Path(f"/proc/{pid}/task").iterdir():
        with_run, with_wait, _ = (int(v) for v in (task / "schedstat").read_text().split())
        run, wait = run + with_run, wait + with_wait
    return run / 1e9, wait / 1e9


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def agents(http: httpx.Client) -> list[dict]:
    return http.get("/api/agents").json()["agents"]


def wait(http: httpx.Client, condition, timeout_s: float) -> list[dict]:
    deadline = time.monotonic() + timeout_s
    while True:
        state = agents(http)
        if condition(state) or time.monotonic() > deadline:
            return state
        time.sleep(0.1)


def loops(http: httpx.Client) -> dict[str, dict]:
    return {loop["name"]: loop for loop in http.get("/api/health").json()["loops"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agents", type=int, default=100)
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--window", type=float, default=20.0, help="measurement window while flying [s]")
    parser.add_argument("--planner", default="pipeline")
    parser.add_argument("--no-ui", action="store_true")
    parser.add_argument("--no-record", action="store_true", help="do not record the session (recorded by default)")
    args = parser.parse_args()

    physical = args.agents // 2
    rest_port, ui_port = free_port(), free_port()
    # Issue #4 measures simulated agents: without --simulated-only, gcs up would emulate PX4 for the physical ones.
    command = [str(GCS), "up", "--simulated-only", "--physical", str(physical),
               "--virtual", str(args.agents - physical),
               "--planner", args.planner, "--port", str(rest_port), "--ui-port", str(ui_port), "--token", TOKEN]
    if args.no_ui:
        command.append("--no-ui")
    if args.no_record:
        command.append("--no-record")
    print(f"server benchmark: {args.agents} simulated agents ({physical} physical stand-ins), world forest, "
          f"planner {args.planner}, UI {'off' if args.no_ui else 'on'}, {os.cpu_count()} CPUs, "
          f"load average before start {os.getloadavg()[0]:.1f}")
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        run(args, process.pid, f"http://127.0.0.1:{rest_port}")
    finally:
        process.terminate()
        process.wait(timeout=20)


def run(args: argparse.Namespace, server_pid: int, rest_url: str) -> None:
    with httpx.Client(base_url=rest_url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30.0) as http:
        deadline = time.monotonic() + 120.0
        while True:
            try:
                http.get("/api/health").raise_for_status()
                break
            except httpx.HTTPError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        # The planner is the spawned multiprocessing child of the server.
        planner_pids = [c for c in children(server_pid) if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]
        planner_pid = planner_pids[0] if planner_pids else None
        http.post("/api/swarm/arm").raise_for_status()
        http.post("/api/swarm/takeoff").raise_for_status()
        wait(http, lambda s: all(a["state"] == "hovering" for a in s), 30.0)
        goal = http.post("/api/swarm/goal", json={"position_m": [3.0, 0.0, 1.5], "spacing_m": 0.7})
        accepted = len(goal.json().get("accepted", []))
        print(f"swarm goal accepted by {accepted}/{args.agents} agents (the others' grid slots hit pillars)")

        time.sleep(1.0)
        before, wall0 = loops(http), time.monotonic()
        cpu0 = cpu_seconds(server_pid)
        sched0 = cpu_wait_seconds(server_pid)
        cpu_planner0 = cpu_seconds(planner_pid) if planner_pid else 0.0
        time.sleep(args.window)
        after, wall1 = loops(http), time.monotonic()
        cpu1 = cpu_seconds(server_pid)
        sched1 = cpu_wait_seconds(server_pid)
        cpu_planner1 = cpu_seconds(planner_pid) if planner_pid else 0.0
        elapsed = wall1 - wall0
        print(f"\nloops over {elapsed:.1f} s while flying (target rate, achieved, overruns, lateness p99):")
        worst = 0.0
        for name in ("physics", "control", "planning", "ui"):
            if name not in after:
                continue
            ticks = after[name]["ticks"] - before[name]["ticks"]
            overruns = after[name]["overruns"] - before[name]["overruns"]
            skipped = after[name]["skipped"] - before[name]["skipped"]
            # Physics and UI count missed periods as skipped (not ticked); planning ticks include its skips.
            fraction = overruns / max(ticks + (skipped if name in ("physics", "ui") else 0), 1)
            worst = max(worst, fraction)
            extra = ""
            if name == "planning":
                p50, top = after[name]["update_p50_ms"], after[name]["update_max_ms"]
                extra = f", planner update p50 {p50:.0f} ms max {top:.0f} ms"
            print(f"  {name:9s} {after[name]['target_hz']:6.1f} Hz  {ticks / elapsed:7.1f} Hz  "
                  f"{overruns:5d} ({100 * fraction:5.2f} %)  late p99 {after[name]['late_p99_ms']:6.1f} ms{extra}")
        print(f"  CPU: server process {100 * (cpu1 - cpu0) / elapsed:.0f} % of one core"
              + (f", planner process {100 * (cpu_planner1 - cpu_planner0) / elapsed:.0f} %" if planner_pid else ""))
        waiting = 100 * (sched1[1] - sched0[1]) / elapsed
        print(f"  server threads waited for a CPU {waiting:.0f} % of the time (runnable, not running; "
              f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")
        print(f"  target <= 1 % overruns per loop: {'met' if worst <= 0.01 else 'NOT met'} (worst {100 * worst:.2f} %)")

        latencies, round_trips, to_handler = [], [], []
        for trial in range(args.trials):
            wait(http, lambda s: all(a["on_ground"] for a in s), 10.0)
            http.post("/api/swarm/disarm")
            http.post("/api/swarm/arm")
            http.post("/api/swarm/takeoff")
            time.sleep(0.6)  # climbing: motors spinning, controller and planner loops busy
            sent = time.monotonic()
            response = http.post("/api/swarm/estop")
            returned = time.monotonic()
            response.raise_for_status()
            state = agents(http)
            if not all(a["motors_off"] and a["state"] == "estop" for a in state):
                raise RuntimeError(f"trial {trial}: not every agent stopped")
            latencies.append(max(a["motors_off_at_s"] for a in state) - sent)
            round_trips.append(returned - sent)
            to_handler.append(response.json()["received_at_s"] - sent)
        latency_ms = np.array(latencies) * 1e3
        print(f"\ne-stop latency over {args.trials} trials (REST request sent -> every agent's motors commanded off):")
        print(f"  p50 {np.percentile(latency_ms, 50):.2f} ms  p99 {np.percentile(latency_ms, 99):.2f} ms  "
              f"max {latency_ms.max():.2f} ms  (HTTP round trip p50 {np.percentile(round_trips, 50) * 1e3:.2f} ms)")
        handler_ms = np.array(to_handler) * 1e3
        inside_ms = latency_ms - handler_ms
        print(f"  of which request sent -> REST handler started: p50 {np.percentile(handler_ms, 50):.2f} ms, "
              f"p99 {np.percentile(handler_ms, 99):.2f} ms; handler -> motors off: p50 "
              f"{np.percentile(inside_ms, 50):.3f} ms, p99 {np.percentile(inside_ms, 99):.3f} ms")
        print(f"  target p99 <= 20 ms: {'met' if np.percentile(latency_ms, 99) <= 20.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
