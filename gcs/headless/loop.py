"""Headless closed-loop flight: simulator + position controller + reference, on a simulated clock.

Shared by `gcs sim`, the benchmarks and the validation suites. The simulator steps at its
own rate (default 500 Hz); the controller runs every `physics_steps_per_control` steps with
its command held in between (zero-order hold, as a real offboard link does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gcs.flightlog import FlightLog
from gcs.types import AttitudeTarget, QuadState, TrajectorySample


class _Simulator(Protocol):
    dt: float
    time_s: float

    @property
    def state(self) -> QuadState: ...

    def step(self, command: AttitudeTarget, steps: int = 1) -> QuadState: ...


class _Controller(Protocol):
    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget: ...


ReferenceFunction = Callable[[float], TrajectorySample]
"""Reference of all N agents at a time [s]: a TrajectorySample with arrays shaped (N, ...)."""


@dataclass(frozen=True)
class FlightRecord:
    """Samples of a closed-loop flight at the control rate, shapes (T, N, ...).

    Attributes:
        t: sample times [s], (T,).
        position, velocity: [m], [m/s]; ENU, (T, N, 3).
        quaternion: wxyz body->world, (T, N, 4).
        body_rates: [rad/s; FLU], (T, N, 3).
        thrust: commanded collective thrust [N], (T, N).
        reference: TrajectorySample with arrays (T, N, ...), the reference at each t.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    body_rates: np.ndarray
    thrust: np.ndarray
    reference: TrajectorySample

    @property
    def agent_count(self) -> int:
        return int(self.position.shape[1])

    def position_error(self) -> np.ndarray:
        """|reference - actual| [m], (T, N)."""
        return np.linalg.norm(self.reference.position - self.position, axis=-1)

    def flight_log(self, agent: int, meta: dict) -> FlightLog:
        """One agent's flight in the DESIGN §8 flight-log form."""
        ref = self.reference
        reference = np.concatenate(
            [ref.position[:, agent], ref.velocity[:, agent], ref.acceleration[:, agent], ref.yaw[:, agent, None]],
            axis=1,
        )
        return FlightLog(
            t=self.t,
            position=self.position[:, agent],
            quaternion=self.quaternion[:, agent],
            thrust=self.thrust[:, agent],
            velocity=self.velocity[:, agent],
            body_rates=self.body_rates[:, agent],
            reference=reference,
            meta=dict(meta),
        )


def fly(
    simulator: _Simulator,
    controller: _Controller,
    reference: ReferenceFunction,
    duration_s: float,
    *,
    control_rate_hz: float = 50.0,
    on_progress: Callable[[float], None] | None = None,
) -> FlightRecord:
    """Fly `reference` for `duration_s` and record every control tick.

    The sample at tick k is the state the controller saw and the command it sent.
    """
    steps_per_control = max(1, round(1.0 / (control_rate_hz * simulator.dt)))
    control_dt = steps_per_control * simulator.dt
    ticks = round(duration_s / control_dt)
    if ticks < 1:
        raise ValueError(f"duration {duration_s} s is shorter than one control period ({control_dt} s)")
    columns: dict[str, list[np.ndarray]] = {
        name: [] for name in ("position", "velocity", "quaternion", "body_rates", "thrust")
    }
    references: list[TrajectorySample] = []
    times = np.empty(ticks)
    start_s = simulator.time_s
    for tick in range(ticks):
        state = simulator.state
        t = simulator.time_s - start_s
        sample = reference(t)
        command = controller.compute(state, sample, control_dt)
        times[tick] = t
        columns["position"].append(state.position)
        columns["velocity"].append(state.velocity)
        columns["quaternion"].append(state.quaternion)
        columns["body_rates"].append(state.body_rates)
        columns["thrust"].append(command.thrust)
        references.append(sample)
        simulator.step(command, steps_per_control)
        if on_progress is not None:
            on_progress(control_dt)
    stacked = {name: np.stack(values) for name, values in columns.items()}
    return FlightRecord(t=times, reference=TrajectorySample.stack(references), **stacked)
