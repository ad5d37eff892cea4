"""The closed loop on a simulated clock: a plant, a controller at its rate, a reference; the one runner.

`closed_loop` is the loop every headless run shares: `gcs sim` and the benchmarks (`fly`), the
planner scenarios (`gcs.headless.scenario`), the synthetic validation flights and the
closed-loop gap (`gcs.sim2real`). At each control tick it reads the plant's state, takes the
reference for that tick, computes the command and hands the tick to the caller, which records
what it needs (or stops the run by leaving the loop); then the plant holds the command for
`steps_per_control` physics steps (zero-order hold, as a real offboard link does). The plant is
the simulator (500 Hz by default) or any object with a `state` and a `step`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

import numpy as np

from gcs.flightlog import FlightLog
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

StateT = TypeVar("StateT")
CommandT = TypeVar("CommandT")
_StateOut = TypeVar("_StateOut", covariant=True)
_StateIn = TypeVar("_StateIn", contravariant=True)
_CommandOut = TypeVar("_CommandOut", covariant=True)
_CommandIn = TypeVar("_CommandIn", contravariant=True)


class Plant(Protocol[_StateOut, _CommandIn]):
    """What the loop flies: the simulator, or a simpler model of the vehicles."""

    @property
    def state(self) -> _StateOut: ...

    def step(self, command: _CommandIn, steps: int, /) -> object: ...


class Law(Protocol[_StateIn, _CommandOut]):
    """What closes the loop: a controller (or, for a plant that tracks references itself, the reference)."""

    def compute(self, state: _StateIn, reference: TrajectorySample, dt: float, /) -> _CommandOut: ...


TickReference = Callable[[int, float, StateT], TrajectorySample]
"""The reference at control tick k, time t [s] and the state then: TrajectorySample with arrays (N, ...)."""


@dataclass(frozen=True, slots=True)
class ControlTick(Generic[StateT, CommandT]):
    """One control tick: what the controller saw and what it commanded.

    Attributes:
        index: tick number k from 0.
        time_s: time of the tick [s] (k x control period, or the caller's clock).
        state: the plant's state at the tick.
        reference: the reference given to the controller.
        command: the command held until the next tick.
    """

    index: int
    time_s: float
    state: StateT
    reference: TrajectorySample
    command: CommandT


@dataclass(frozen=True, slots=True)
class ControlTiming:
    """Physics steps per control tick, the control period [s] they make and the number of ticks of a run."""

    steps_per_control: int
    control_dt_s: float
    ticks: int

    @staticmethod
    def of(physics_dt_s: float, control_rate_hz: float, duration_s: float) -> ControlTiming:
        """A controller at `control_rate_hz`, rounded to whole physics steps of `physics_dt_s` [s], for `duration_s`."""
        steps = max(1, round(1.0 / (control_rate_hz * physics_dt_s)))
        control_dt_s = steps * physics_dt_s
        ticks = round(duration_s / control_dt_s)
        if ticks < 1:
            raise ValueError(f"duration {duration_s} s is shorter than one control period ({control_dt_s} s)")
        return ControlTiming(steps, control_dt_s, ticks)


def closed_loop(
    plant: Plant[StateT, CommandT],
    controller: Law[StateT, CommandT],
    reference: TickReference[StateT],
    *,
    ticks: int,
    control_dt_s: float,
    steps_per_control: int,
    clock: Callable[[], float] | None = None,
) -> Iterator[ControlTick[StateT, CommandT]]:
    """Fly `ticks` control ticks, yielding each one before the plant holds its command.

    Args:
        plant: the vehicles (its state is read at every tick).
        controller: the law run at every tick with the control period `control_dt_s` [s].
        reference: the reference of each tick (see `TickReference`).
        ticks: how many control ticks.
        control_dt_s: the control period [s], passed to the controller (and the tick times).
        steps_per_control: physics steps the plant holds each command for.
        clock: the time of a tick [s]; None: tick index x `control_dt_s`.

    Leaving the loop (break) ends the flight at that tick, before its command is flown.
    """
    for index in range(ticks):
        state = plant.state
        time_s = index * control_dt_s if clock is None else clock()
        sample = reference(index, time_s, state)
        command = controller.compute(state, sample, control_dt_s)
        yield ControlTick(index, time_s, state, sample, command)
        plant.step(command, steps_per_control)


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

    The sample at tick k is the state the controller saw and the command it sent; tick times
    are the simulator's clock since the start.
    """
    timing = ControlTiming.of(simulator.dt, control_rate_hz, duration_s)
    start_s = simulator.time_s
    times, states, thrusts, references = [], [], [], []
    for tick in closed_loop(
        simulator,
        controller,
        lambda _index, time_s, _state: reference(time_s),
        ticks=timing.ticks,
        control_dt_s=timing.control_dt_s,
        steps_per_control=timing.steps_per_control,
        clock=lambda: simulator.time_s - start_s,
    ):
        times.append(tick.time_s)
        states.append(tick.state)
        thrusts.append(tick.command.thrust)
        references.append(tick.reference)
        if on_progress is not None:
            on_progress(timing.control_dt_s)
    flown = QuadState.stack(states)
    return FlightRecord(
        t=np.array(times),
        position=flown.position,
        velocity=flown.velocity,
        quaternion=flown.quaternion,
        body_rates=flown.body_rates,
        thrust=np.stack(thrusts),
        reference=TrajectorySample.stack(references),
    )
