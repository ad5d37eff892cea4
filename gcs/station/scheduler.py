"""One clock, fixed rates: a deadline-based scheduler for physics, control and planning ticks.

Physics step k is due at t0 + k / physics_hz on the injected monotonic clock; a control
tick precedes every (physics_hz / control_hz)-th step and a planning tick every
(physics_hz / planning_hz)-th, so the three rates interleave exactly in station time
whatever the wall clock does. On each wake the scheduler runs every tick that is due, the
physics in batches up to the next control boundary (catching up after a slow tick), and
counts a tick as an overrun when it starts more than its tolerance after its deadline:
one control period for physics (batching within a control period is by design) and one
own period for the other loops. After a stall longer than `max_catch_up_s` the missing
steps are counted as skipped overruns and the schedule is re-anchored instead of racing.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

import numpy as np

from gcs.station.gil import GilHandOver

Clock = Callable[[], float]
"""Monotonic time source [s]."""

_LATENESS_WINDOW = 2048
HAND_OVER_STEPS = 2
"""With a hand-over, physics runs at most this many steps per call (100 agents and 50 twins: ~0.5 ms a step);
single steps cost ~10 % more loop CPU in call overhead."""


@dataclass
class LoopStats:
    """Timing of one loop: ticks, overruns, lateness [s] and busy time [s]."""

    name: str
    rate_hz: float
    tolerance_s: float
    ticks: int = 0
    overruns: int = 0
    skipped: int = 0
    busy_s: float = 0.0
    max_late_s: float = 0.0
    _recent: np.ndarray = field(default_factory=lambda: np.zeros(_LATENESS_WINDOW))
    _cursor: int = 0

    def record(self, late_s: float, busy_s: float, ticks: int = 1, overruns: int = 0) -> None:
        self.ticks += ticks
        self.overruns += overruns
        self.busy_s += busy_s
        self.max_late_s = max(self.max_late_s, late_s)
        self._recent[self._cursor % _LATENESS_WINDOW] = late_s
        self._cursor += 1

    def summary(self, elapsed_s: float) -> dict[str, float | int | str]:
        """Achieved rate, overruns and lateness percentiles since the start."""
        recent = self._recent[: min(self._cursor, _LATENESS_WINDOW)]
        return {
            "name": self.name,
            "target_hz": self.rate_hz,
            "achieved_hz": self.ticks / elapsed_s if elapsed_s > 0 else 0.0,
            "ticks": self.ticks,
            "overruns": self.overruns,
            "skipped": self.skipped,
            "overrun_fraction": self.overruns / max(self.ticks + self.skipped, 1),
            "late_p50_ms": float(np.percentile(recent, 50) * 1e3) if recent.size else 0.0,
            "late_p99_ms": float(np.percentile(recent, 99) * 1e3) if recent.size else 0.0,
            "late_max_ms": self.max_late_s * 1e3,
            "busy_fraction": self.busy_s / elapsed_s if elapsed_s > 0 else 0.0,
            "tolerance_ms": self.tolerance_s * 1e3,
        }


def _ratio(high_hz: float, low_hz: float, what: str) -> int:
    ratio = high_hz / low_hz
    if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(f"the physics rate must be a whole multiple of the {what} rate ({high_hz} / {low_hz} Hz)")
    return round(ratio)


class FixedRateScheduler:
    """Runs physics, control and planning callbacks at fixed rates of one clock.

    Args:
        physics_hz, control_hz, planning_hz: rates [Hz]; physics a whole multiple of the others.
        on_physics: advance physics by n steps.
        on_control: control tick at station time t [s].
        on_planning: planning tick at station time t [s].
        clock: monotonic time source [s].
        max_catch_up_s: longest backlog [s] run to catch up before re-anchoring.
        hand_over: called after every control and planning tick and between physics batches of at
            most `HAND_OVER_STEPS` steps, so that other threads get the GIL within a stretch of loop
            work (`gcs.station.gil`); None: physics in batches up to the next tick, no hand-over.
    """

    def __init__(
        self,
        *,
        physics_hz: float,
        control_hz: float,
        planning_hz: float,
        on_physics: Callable[[int], None],
        on_control: Callable[[float], None],
        on_planning: Callable[[float], None],
        clock: Clock = time.monotonic,
        max_catch_up_s: float = 0.25,
        hand_over: GilHandOver | None = None,
    ) -> None:
        self.dt = 1.0 / physics_hz
        self.control_every = _ratio(physics_hz, control_hz, "control")
        self.planning_every = _ratio(physics_hz, planning_hz, "planning")
        self._on_physics, self._on_control, self._on_planning = on_physics, on_control, on_planning
        self.clock = clock
        self.max_catch_up_steps = max(1, round(max_catch_up_s / self.dt))
        control_period = 1.0 / control_hz
        self.physics = LoopStats("physics", physics_hz, control_period)
        self.control = LoopStats("control", control_hz, control_period)
        self.planning = LoopStats("planning", planning_hz, 1.0 / planning_hz)
        self.steps = 0
        self._t0 = 0.0
        self._started_at = 0.0
        self.started = False
        self.hand_over = hand_over

    @property
    def time_s(self) -> float:
        """Station time [s]: physics steps done x dt."""
        return self.steps * self.dt

    def start(self) -> None:
        self._t0 = self._started_at = self.clock()
        self.started = True

    def elapsed_s(self) -> float:
        return self.clock() - self._started_at if self.started else 0.0

    def deadline(self, step: int) -> float:
        return self._t0 + step * self.dt

    def run_steps(self, steps: int) -> None:
        """Run `steps` physics steps with their control and planning ticks, ignoring the wall clock."""
        self._run_until(self.steps + steps, timed=False)

    def run_due(self) -> None:
        """Run the ticks due by now on the clock, up to the next control boundary, then return.

        Returning after at most one control period of work lets the event loop serve other
        callbacks (an e-stop from REST or the UI) between segments while catching up.
        """
        if not self.started:
            self.start()
        due = math.floor((self.clock() - self._t0) / self.dt) + 1
        if due <= self.steps:
            return
        backlog = due - self.steps
        if backlog > self.max_catch_up_steps:
            skipped = backlog - self.max_catch_up_steps
            self.physics.skipped += skipped
            self.physics.overruns += skipped
            self._t0 += skipped * self.dt
            due -= skipped
        boundary = self.steps + self.control_every - self.steps % self.control_every
        self._run_until(min(due, boundary), timed=True)

    def _run_until(self, target: int, *, timed: bool) -> None:
        clock, hand_over = self.clock, self.hand_over
        while self.steps < target:
            if self.steps % self.planning_every == 0:
                self._tick(self.planning, lambda: self._on_planning(self.time_s), timed)
                if hand_over is not None:
                    hand_over()
            if self.steps % self.control_every == 0:
                self._tick(self.control, lambda: self._on_control(self.time_s), timed)
                if hand_over is not None:
                    hand_over()
            batch = min(target - self.steps, self.control_every - self.steps % self.control_every)
            if hand_over is not None:
                batch = min(batch, HAND_OVER_STEPS)
                hand_over()
            start = clock()
            self._on_physics(batch)
            busy = clock() - start
            if timed:
                late = start - self.deadline(self.steps)
                # Steps j of the batch are late by late - (j - first) dt; count those beyond tolerance.
                beyond = math.floor((late - self.physics.tolerance_s) / self.dt) + 1
                self.physics.record(max(late, 0.0), busy, ticks=batch, overruns=min(max(beyond, 0), batch))
            else:
                self.physics.record(0.0, busy, ticks=batch)
            self.steps += batch

    def _tick(self, stats: LoopStats, work: Callable[[], None], timed: bool) -> None:
        start = self.clock()
        work()
        busy = self.clock() - start
        late = max(start - self.deadline(self.steps), 0.0) if timed else 0.0
        stats.record(late, busy, overruns=int(late > stats.tolerance_s))

    async def run(self, stop: asyncio.Event, sleep: Callable[[float], Awaitable[object]] = asyncio.sleep) -> None:
        """Run until `stop` is set, sleeping until the next physics deadline between wakes (0 when behind)."""
        self.start()
        while not stop.is_set():
            self.run_due()
            delay = max(self.deadline(self.steps) - self.clock(), 0.0)
            await sleep(delay)
            if delay > 0.0 and self.hand_over is not None:
                self.hand_over.rested()


class PeriodicLoop:
    """A single fixed-rate loop (the UI): latest state wins, a late tick is counted and not repeated.

    Args:
        name: loop name in the health report.
        rate_hz: rate [Hz].
        work: the tick.
        clock: monotonic time source [s].
    """

    def __init__(self, name: str, rate_hz: float, work: Callable[[], None], clock: Clock = time.monotonic) -> None:
        self.period_s = 1.0 / rate_hz
        self.work = work
        self.clock = clock
        self.stats = LoopStats(name, rate_hz, self.period_s)
        self._next = 0.0
        self._started_at = 0.0

    def elapsed_s(self) -> float:
        return self.clock() - self._started_at

    async def run(self, stop: asyncio.Event, sleep: Callable[[float], Awaitable[object]] = asyncio.sleep) -> None:
        self._next = self._started_at = self.clock()
        while not stop.is_set():
            start = self.clock()
            late = max(start - self._next, 0.0)
            missed = math.floor(late / self.period_s)
            self.work()
            busy = self.clock() - start
            self.stats.record(late, busy, overruns=int(missed > 0))
            self.stats.skipped += missed
            self._next += (missed + 1) * self.period_s
            await sleep(max(self._next - self.clock(), 0.0))


class CpuMeter:
    """Process CPU use [% of one core] between successive samples."""

    def __init__(self, clock: Clock = time.monotonic) -> None:
        self.clock = clock
        self._wall = clock()
        self._cpu = time.process_time()
        self.percent = 0.0

    def sample(self, min_window_s: float = 0.5) -> float:
        wall, cpu = self.clock(), time.process_time()
        if wall - self._wall >= min_window_s:
            self.percent = 100.0 * (cpu - self._cpu) / (wall - self._wall)
            self._wall, self._cpu = wall, cpu
        return self.percent
