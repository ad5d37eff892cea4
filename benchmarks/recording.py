"""Recording overhead: 100 agents recorded at 100 Hz (states) and 50 Hz (references, setpoints).

Prints the CPU time the recorder needs per second of session (its share of one core, the
server's budget) and the file size per minute. Targets: <= 5% CPU, <= 50 MB per minute.
Usage: .venv/bin/python benchmarks/recording.py [--agents 100] [--seconds 60]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs.recording.reader import read_session
from gcs.recording.recorder import SessionRecorder
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

STATE_RATE_HZ = 100.0
CONTROL_RATE_HZ = 50.0
CPU_TARGET = 0.05
SIZE_TARGET_MB_PER_MIN = 50.0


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=60.0, help="session length [s of recorded time]")
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    ticks = int(args.seconds * STATE_RATE_HZ)
    states = flight(args.agents, ticks, rng)
    ids = [str(i) for i in range(args.agents)]
    flight_states = ["mission"] * args.agents
    every = round(STATE_RATE_HZ / CONTROL_RATE_HZ)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.mcap"
        cpu_start = time.process_time()
        wall_start = time.perf_counter()
        with SessionRecorder(path) as recorder:
            for k, state in enumerate(states):
                t = k / STATE_RATE_HZ
                recorder.record_states(t, ids, flight_states, state)
                if k % every == 0:
                    recorder.record_references(t, ids, TrajectorySample.hold(state.position))
                    recorder.record_setpoints(
                        t,
                        ids,
                        AttitudeTarget(
                            np.full(args.agents, 1.9),
                            state.quaternion,
                            np.zeros((args.agents, 3)),
                            np.zeros((args.agents, 3)),
                        ),
                    )
        cpu = time.process_time() - cpu_start
        wall = time.perf_counter() - wall_start
        size_mb = path.stat().st_size / 1e6
        read_start = time.perf_counter()
        session = read_session(path)
        read_s = time.perf_counter() - read_start
        assert session.complete and session.states().position.shape == (ticks, args.agents, 3)
    share = cpu / args.seconds
    per_minute = size_mb * 60.0 / args.seconds
    print(
        f"recording {args.agents} agents, states at {STATE_RATE_HZ:.0f} Hz, references/setpoints at "
        f"{CONTROL_RATE_HZ:.0f} Hz, {args.seconds:.0f} s of session"
    )
    print(f"{'metric':<32}{'value':>12}{'target':>12}")
    print(f"{'CPU share of one core':<32}{100 * share:>11.2f}%{100 * CPU_TARGET:>11.0f}%")
    print(f"{'file size per minute':<32}{per_minute:>9.1f} MB{SIZE_TARGET_MB_PER_MIN:>9.0f} MB")
    print(f"{'messages written':<32}{recorder.message_count:>12}")
    print(f"{'wall time to record':<32}{wall:>10.2f} s")
    print(f"{'read back (all channels)':<32}{read_s:>10.2f} s")
    ok = share <= CPU_TARGET and per_minute <= SIZE_TARGET_MB_PER_MIN
    print("targets met" if ok else "TARGETS MISSED")


if __name__ == "__main__":
    main()
