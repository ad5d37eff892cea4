"""Simulator throughput: agent-steps per second and real-time factor for N = 1 ... 1000 agents.

Every row runs the full NUSwarm model (rotor drag, rolling moment, motor lag) at 500 Hz with
the PX4-like inner loop every physics step. Rows:
  - "hover target": one AttitudeTarget (thrust = weight, level) held for all steps;
  - "rpt @ 50 Hz": the RPT controller (`gcs.control.make_controller("rpt", ...)`) computing a new
    command every 10 physics steps, holding position;
  - "physics only": rotor speed commands straight to the rigid body (no inner loop).
For comparison, rotorpy (an independent simulator; scipy RK45 per step) flies one vehicle
with its default quadrotor (hummingbird params), `Multirotor` and `SE3Control` on its
circular trajectory for 10 s at 100 Hz through its `vehicle.step` loop.

Timings are wall-clock in one process, best and median of short chunks (other jobs on a shared
machine inflate single long timings); "vs rotorpy/step" compares agent-steps per second (ours are
2 ms steps, rotorpy's 10 ms), "vs rotorpy/sim-s" compares agent-seconds simulated per wall second.

Run: `.venv/bin/python benchmarks/sim_throughput.py [--seconds 2] [--agents 1 10 100 1000]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np

from gcs.sim_agents import Simulator
from gcs.types import QuadState, TrajectorySample
from gcs.vehicle import load_vehicle

PHYSICS_RATE_HZ = 500.0
CONTROL_RATE_HZ = 50.0
HOVER_HEIGHT_M = 2.0
TARGET_AGENT_STEPS_PER_S = 500_000.0
"""1000 agents at 500 Hz in real time."""
ROTORPY_DURATION_S = 10.0
ROTORPY_RATE_HZ = 100.0
CHUNK_S = 0.2
"""Simulated seconds per timed chunk of our simulator; rows report the best and the median chunk."""


@dataclasses.dataclass(frozen=True)
class Row:
    """Throughput of one configuration [agent-steps/s]: best chunk, median chunk; real-time factor of the best."""

    label: str
    agents: int
    steps_per_s: float
    median_steps_per_s: float
    real_time_factor: float


def hovering(count: int, rotor_speed: float) -> QuadState:
    position = np.zeros((count, 3))
    position[:, 0] = np.arange(count)
    position[:, 2] = HOVER_HEIGHT_M
    rest = QuadState.at_rest(position)
    return dataclasses.replace(rest, rotor_speeds=np.full((count, 4), rotor_speed))


def _chunk_times(run: Callable[[], None], chunks: int) -> np.ndarray:
    times = np.empty(chunks)
    for k in range(chunks):
        start = time.perf_counter()
        run()
        times[k] = time.perf_counter() - start
    return times


def bench_ours(count: int, mode: str, seconds: float) -> Row:
    """Time `seconds` of simulated flight of `count` NUSwarm agents in chunks of CHUNK_S."""
    vehicle = load_vehicle("nuswarm")
    sim = Simulator(
        vehicle, count, rate_hz=PHYSICS_RATE_HZ, initial_state=hovering(count, vehicle.hover_rotor_speed_rad_s)
    )
    per_command = round(PHYSICS_RATE_HZ / CONTROL_RATE_HZ)
    steps = round(CHUNK_S * PHYSICS_RATE_HZ)
    if mode == "hover target":
        command = sim.hover_command()
        sim.step(command, steps=10)  # warm-up

        def run() -> None:
            sim.step(command, steps=steps)

    elif mode == "rpt @ 50 Hz":
        from gcs.control import make_controller

        controller = make_controller("rpt", sim.params)
        reference = TrajectorySample.hold(sim.state.position)
        period = 1.0 / CONTROL_RATE_HZ
        sim.step(controller.compute(sim.state, reference, period), steps=per_command)

        def run() -> None:
            for _ in range(steps // per_command):
                sim.step(controller.compute(sim.state, reference, period), steps=per_command)

    elif mode == "physics only":
        rotor_command = sim.state.rotor_speeds.copy()
        sim.step_rotor_speeds(rotor_command, steps=10)

        def run() -> None:
            sim.step_rotor_speeds(rotor_command, steps=steps)

    else:
        raise ValueError(f"unknown mode {mode!r}")
    times = _chunk_times(run, max(1, round(seconds / CHUNK_S)))
    return Row(mode, count, count * steps / times.min(), count * steps / np.median(times), CHUNK_S / times.min())


def bench_rotorpy() -> Row | None:
    """rotorpy's Multirotor + SE3Control on its circular trajectory, one vehicle; None if not installed."""
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
        from rotorpy.vehicles.hummingbird_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return None
    vehicle = Multirotor(quad_params)
    controller = SE3Control(quad_params)
    # A level circle of radius 1 m at 1 m height, one lap every 5 s.
    trajectory = ThreeDCircularTraj(
        center=np.array([0.0, 0.0, 1.0]), radius=np.array([1.0, 1.0, 0.0]), freq=np.array([0.2, 0.2, 0.0])
    )
    state = {key: np.array(value, dtype=float) for key, value in vehicle.initial_state.items()}
    state["x"] = trajectory.update(0.0)["x"].astype(float)
    state["v"] = trajectory.update(0.0)["x_dot"].astype(float)
    dt = 1.0 / ROTORPY_RATE_HZ
    steps_per_second = round(ROTORPY_RATE_HZ)
    clock = {"k": 0}

    def run() -> None:  # one simulated second
        nonlocal state
        for _ in range(steps_per_second):
            t = clock["k"] * dt
            control = controller.update(t, state, trajectory.update(t))
            state = vehicle.step(state, control, dt)
            clock["k"] += 1

    times = _chunk_times(run, round(ROTORPY_DURATION_S))
    error = float(np.linalg.norm(state["x"] - trajectory.update(clock["k"] * dt)["x"]))
    print(
        f"rotorpy: circle r = 1 m for {ROTORPY_DURATION_S:.0f} s at {ROTORPY_RATE_HZ:.0f} Hz, final error {error:.3f} m"
    )
    rate = steps_per_second / times
    return Row("rotorpy SE3 circle @ 100 Hz", 1, rate.max(), float(np.median(rate)), 1.0 / times.min())


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per row (default 2)")
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 10, 100, 1000])
    args = parser.parse_args(argv)

    try:
        import gcs.control

        modes = ["hover target", "rpt @ 50 Hz", "physics only"] if hasattr(gcs.control, "make_controller") else []
    except ImportError:
        modes = []
    if not modes:
        print("gcs.control.make_controller not available: holding a hover AttitudeTarget instead of RPT")
        modes = ["hover target", "physics only"]

    rows = [bench_ours(n, mode, args.seconds) for n in args.agents for mode in modes]
    reference = bench_rotorpy()
    if reference is not None:
        rows.append(reference)

    print(
        f"\nNUSwarm full model at {PHYSICS_RATE_HZ:.0f} Hz, {args.seconds:g} s simulated per row "
        f"in {CHUNK_S:g} s chunks (best chunk; median in brackets)"
    )
    header = f"{'mode':<28} {'N':>5} {'agent-steps/s':>14} {'(median)':>12} {'real-time x':>12}"
    if reference is not None:
        header += f" {'vs rotorpy/step':>16} {'vs rotorpy/sim-s':>17}"
    print(header)
    for row in rows:
        median = f"({row.median_steps_per_s:,.0f})"
        line = f"{row.label:<28} {row.agents:>5} {row.steps_per_s:>14,.0f} {median:>12} {row.real_time_factor:>12.2f}"
        if reference is not None:
            per_step = row.steps_per_s / reference.steps_per_s
            # Agent-seconds simulated per wall second, relative to rotorpy's.
            per_second = row.real_time_factor * row.agents / reference.real_time_factor
            line += f" {per_step:>16.2f} {per_second:>17.2f}"
        print(line)
    full = [r for r in rows if r.agents == 1000 and r.label == "hover target"]
    if full:
        verdict = "meets" if full[0].steps_per_s >= TARGET_AGENT_STEPS_PER_S else "misses"
        print(
            f"\n1000 agents with the inner loop: {full[0].steps_per_s:,.0f} agent-steps/s, {verdict} the "
            f"{TARGET_AGENT_STEPS_PER_S:,.0f} target (1000 agents at 500 Hz in real time)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
