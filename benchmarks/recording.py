"""Recording overhead: 100 agents, states recorded at 100 Hz, references and setpoints at 50 Hz.

Targets (issue #6): <= 5% CPU (of one core, the server's budget) and <= 50 MB per minute.

1. Inside the operator server, the figure the CPU target is about: the real server (REST,
   station loops, planner process) with the agents flying back and forth, recorded as
   `gcs up` records. The recording's CPU is measured where it runs, as thread CPU time
   (`/api/health` -> recording): the tap on the station's loop thread (`loop_cpu_s`: array
   copies, flag comparisons) and the writer thread (`writer_cpu_s`: encoding, compression,
   writes). Printed as a share of one core and of the server process's CPU over the same
   window. Then the same flight with recording off: the difference in process CPU also
   holds the indirect costs (GIL hand-offs, caches), but on a shared machine it is noisy,
   so it is printed with the load average and repeated `--repeat` times.
2. The recorder alone on synthetic random-walk motion (it compresses worse than a real
   flight): encode + compress + write CPU and the file size per minute (the size target).

Usage: .venv/bin/python benchmarks/recording.py [--agents 100] [--window 20] [--repeat 1] [--seconds 60]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

from gcs.app.server import BackgroundServer
from gcs.app.settings import RecordingConfig, ServerSettings, SwarmGroupConfig
from gcs.recording.reader import read_session
from gcs.recording.recorder import SessionRecorder
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

STATE_RATE_HZ = 100.0
CONTROL_RATE_HZ = 50.0
CPU_TARGET = 0.05
SIZE_TARGET_MB_PER_MIN = 50.0
TOKEN = "bench"
LEG_S = 4.0
"""The swarm is sent to the other side every this many seconds [s] during the window."""
GOALS_M = ((4.0, 0.0, 1.5), (-4.0, 0.0, 1.5))


def flight(agents: int, ticks: int, rng: np.random.Generator) -> list[QuadState]:
    """Smooth, realistic-looking motion (random walk in velocity) so compression is not flattered."""
    position = rng.uniform(-10, 10, size=(agents, 3))
    velocity = np.zeros((agents, 3))
    yaw = rng.uniform(-np.pi, np.pi, size=agents)
    states = []
    dt = 1.0 / STATE_RATE_HZ
    for _ in range(ticks):
        velocity += rng.normal(scale=0.05, size=velocity.shape)
        position = position + velocity * dt
        yaw = yaw + rng.normal(scale=0.01, size=agents)
        q = np.stack(
            [
                np.cos(yaw / 2),
                rng.normal(scale=0.02, size=agents),
                rng.normal(scale=0.02, size=agents),
                np.sin(yaw / 2),
            ],
            axis=1,
        )
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        states.append(
            QuadState(position, velocity.copy(), q, rng.normal(scale=0.1, size=(agents, 3)), np.zeros((agents, 4)))
        )
    return states


def server_window(agents: int, window_s: float, record: Path | None) -> dict[str, float]:
    """Fly the swarm in the real server for `window_s` [s] and measure CPU (and the recording's threads)."""
    physical = agents // 2
    settings = ServerSettings(
        rest_port=0, ui=False, token=TOKEN, planner="direct", world="empty",
        swarm=[SwarmGroupConfig(count=physical, kind="physical"), SwarmGroupConfig(count=agents - physical)],
        recording=RecordingConfig(enabled=record is not None, path=str(record) if record else None),
    )
    with BackgroundServer(settings, timeout_s=60) as server, httpx.Client(
        base_url=server.rest_url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30
    ) as http:
        http.post("/api/swarm/arm").raise_for_status()
        http.post("/api/swarm/takeoff").raise_for_status()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            if all(a["state"] == "hovering" for a in http.get("/api/agents").json()["agents"]):
                break
            time.sleep(0.2)
        before = http.get("/api/health").json()
        cpu_start, wall_start = time.process_time(), time.monotonic()
        leg = 0
        while (elapsed := time.monotonic() - wall_start) < window_s:
            if elapsed >= leg * LEG_S:
                goal = {"position_m": list(GOALS_M[leg % 2]), "spacing_m": 0.7}
                http.post("/api/swarm/goal", json=goal).raise_for_status()
                leg += 1
            time.sleep(min(0.2, max(window_s - elapsed, 0.0)))
        after = http.get("/api/health").json()
        wall = time.monotonic() - wall_start
        process_cpu = time.process_time() - cpu_start
        station_s = after["station_time_s"]
    control = next(loop for loop in after["loops"] if loop["name"] == "control")
    result = {
        "process_cpu_percent": 100 * process_cpu / wall,
        "control_busy_percent": 100 * control["busy_fraction"],
        "control_late_p99_ms": control["late_p99_ms"],
    }
    if record is not None:
        r0, r1 = before["recording"], after["recording"]
        loop_cpu = r1["loop_cpu_s"] - r0["loop_cpu_s"]
        writer_cpu = r1["writer_cpu_s"] - r0["writer_cpu_s"]
        result |= {
            "tap_loop_thread_percent": 100 * loop_cpu / wall,
            "writer_thread_percent": 100 * writer_cpu / wall,
            "recording_percent": 100 * (loop_cpu + writer_cpu) / wall,
            "recording_of_server_percent": 100 * (loop_cpu + writer_cpu) / process_cpu,
            "mb_per_minute": record.stat().st_size / 1e6 / (station_s / 60.0),
            "dropped": r1["dropped"],
        }
    return result


def recorder_alone(agents: int, seconds: float) -> dict[str, float]:
    """Encode, compress and write synthetic motion with the recorder alone (no server)."""
    rng = np.random.default_rng(1)
    ticks = int(seconds * STATE_RATE_HZ)
    states = flight(agents, ticks, rng)
    ids = [str(i) for i in range(agents)]
    flight_states = ["mission"] * agents
    every = round(STATE_RATE_HZ / CONTROL_RATE_HZ)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.mcap"
        cpu_start = time.process_time()
        with SessionRecorder(path) as recorder:
            for k, state in enumerate(states):
                t = k / STATE_RATE_HZ
                recorder.record_states(t, ids, flight_states, state)
                if k % every == 0:
                    recorder.record_references(t, ids, TrajectorySample.hold(state.position))
                    recorder.record_setpoints(
                        t, ids,
                        AttitudeTarget(np.full(agents, 1.9), state.quaternion, np.zeros((agents, 3)),
                                       np.zeros((agents, 3))),
                    )
        cpu = time.process_time() - cpu_start
        size_mb = path.stat().st_size / 1e6
        session = read_session(path)
        if not (session.complete and session.states().position.shape == (ticks, agents, 3)):
            raise RuntimeError(f"{path}: the states did not read back")
    return {"cpu_percent": 100 * cpu / seconds, "mb_per_minute": size_mb * 60.0 / seconds,
            "messages": recorder.message_count}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=100)
    parser.add_argument("--window", type=float, default=20.0, help="server measurement window [s] per run")
    parser.add_argument("--repeat", type=int, default=1, help="recording on/off server runs (interleaved)")
    parser.add_argument("--seconds", type=float, default=60.0, help="synthetic session for the recorder alone [s]")
    args = parser.parse_args()
    print(f"recording {args.agents} agents: states at {STATE_RATE_HZ:.0f} Hz, references/setpoints at "
          f"{CONTROL_RATE_HZ:.0f} Hz; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start")

    on_runs, off_runs = [], []
    with tempfile.TemporaryDirectory() as folder:
        for run in range(args.repeat):
            on_runs.append(server_window(args.agents, args.window, Path(folder) / f"run{run}.mcap"))
            off_runs.append(server_window(args.agents, args.window, None))
    load = os.getloadavg()[0]

    def median(runs: list[dict[str, float]], key: str) -> float:
        return statistics.median(r[key] for r in runs)

    print(f"\n1. inside the server ({args.agents} agents flying {LEG_S:.0f} s legs, planner direct, "
          f"{args.window:.0f} s windows, median of {args.repeat}; load average {load:.1f}):")
    print(f"  {'':<44}{'recording on':>14}{'off':>10}")
    for key in ("process_cpu_percent", "control_busy_percent", "control_late_p99_ms"):
        print(f"  {key:<44}{median(on_runs, key):>14.2f}{median(off_runs, key):>10.2f}")
    for key in ("tap_loop_thread_percent", "writer_thread_percent", "recording_percent",
                "recording_of_server_percent", "mb_per_minute", "dropped"):
        print(f"  {key:<44}{median(on_runs, key):>14.2f}")
    deltas = [on["process_cpu_percent"] - off["process_cpu_percent"] for on, off in zip(on_runs, off_runs, strict=True)]
    print(f"  process CPU on - off (direct + indirect costs, noisy): "
          f"{', '.join(f'{d:+.1f}' for d in deltas)} % of one core")

    alone = recorder_alone(args.agents, args.seconds)
    print(f"\n2. the recorder alone, synthetic random-walk motion, {args.seconds:.0f} s of session:")
    print(f"  {'CPU share of one core':<44}{alone['cpu_percent']:>13.2f}%")
    print(f"  {'file size per minute':<44}{alone['mb_per_minute']:>10.1f} MB")
    print(f"  {'messages written':<44}{alone['messages']:>13.0f}")

    share = median(on_runs, "recording_percent") / 100
    size = max(alone["mb_per_minute"], median(on_runs, "mb_per_minute"))
    print(f"\n{'metric':<46}{'value':>12}{'target':>12}")
    print(f"{'recording CPU in the server [% of one core]':<46}{100 * share:>11.2f}%{100 * CPU_TARGET:>11.0f}%")
    print(f"{'file size per minute (worse of 1 and 2)':<46}{size:>9.1f} MB{SIZE_TARGET_MB_PER_MIN:>9.0f} MB")
    ok = share <= CPU_TARGET and size <= SIZE_TARGET_MB_PER_MIN
    print("targets met" if ok else "TARGETS MISSED")


if __name__ == "__main__":
    main()
