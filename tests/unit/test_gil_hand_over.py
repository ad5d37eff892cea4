"""GIL hand-over points of the server loop (gcs.station.gil): when they pause, the scheduler, a real waiter."""

from __future__ import annotations

import sys
import threading
import time

import numpy as np
import pytest

from gcs.agents.state_machine import Command
from gcs.app.assembly import build
from gcs.app.settings import ServerSettings, SwarmGroupConfig
from gcs.station.commands import OperatorCommand
from gcs.station.gil import GilHandOver
from gcs.station.scheduler import HAND_OVER_STEPS

pytestmark = pytest.mark.unit


class FakeTime:
    def __init__(self) -> None:
        self.now = 0.0
        self.sleeps: list[float] = []

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)


def test_pauses_only_after_every_s_of_work_and_rested_restarts_the_stretch() -> None:
    fake = FakeTime()
    hand_over = GilHandOver(every_s=0.001, pause_s=0.0, clock=fake.clock, sleep=fake.sleep)
    fake.now = 0.0009
    hand_over()
    assert fake.sleeps == []
    fake.now = 0.0011
    hand_over()
    assert fake.sleeps == [0.0] and hand_over.pauses == 1
    fake.now = 0.0015  # 0.4 ms after the pause
    hand_over()
    assert hand_over.pauses == 1
    fake.now = 0.0030
    hand_over.rested()  # the loop blocked on its event loop
    fake.now = 0.0035
    hand_over()
    assert hand_over.pauses == 1


def test_invalid_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="every_s"):
        GilHandOver(every_s=0.0)
    with pytest.raises(ValueError, match="pause_s"):
        GilHandOver(pause_s=-1.0)


def _flight(hand_over: GilHandOver | None) -> tuple[np.ndarray, dict[str, int]]:
    settings = ServerSettings(
        world="empty", planner="direct", ui=False,
        swarm=[SwarmGroupConfig(count=2, kind="physical"), SwarmGroupConfig(count=2)],
    )
    assembly = build(settings, hand_over=hand_over)
    station, scheduler = assembly.station, assembly.scheduler
    station.execute(OperatorCommand(Command.ARM))
    station.execute(OperatorCommand(Command.TAKEOFF))
    scheduler.run_steps(500 * 2)
    ticks = {stats.name: stats.ticks for stats in (scheduler.physics, scheduler.control, scheduler.planning)}
    return station.telemetry.state.position.copy(), ticks


def test_scheduler_with_hand_overs_flies_the_same_steps_and_calls_them_between_steps() -> None:
    calls = []

    class Counting(GilHandOver):
        def __call__(self) -> None:
            calls.append(1)

    with_hand_over, ticks = _flight(Counting())
    batched, batched_ticks = _flight(None)
    assert ticks == batched_ticks == {"physics": 1000, "control": 100, "planning": 20}
    np.testing.assert_allclose(with_hand_over, batched, rtol=0.0, atol=1e-12)
    # Before every physics batch (10 steps between control ticks: 5 batches) and after every control and planning tick.
    assert len(calls) == 1000 // HAND_OVER_STEPS + 100 + 20


def _worst_gil_wait_s(hand_over: GilHandOver | None, duration_s: float) -> float:
    """A loop of numpy work that releases the GIL (> 500 elements) every ~0.1 ms; the worst wait of a sleeper."""
    stop = threading.Event()

    def loop() -> None:
        big = np.ones(900)
        while not stop.is_set():
            total = 0
            for i in range(1000):
                total += i * i
            big * 2.0
            if hand_over is not None:
                hand_over()

    worker = threading.Thread(target=loop, daemon=True)
    worker.start()
    worst = 0.0
    deadline = time.perf_counter() + duration_s
    while time.perf_counter() < deadline:
        before = time.perf_counter()
        time.sleep(0.0005)
        worst = max(worst, time.perf_counter() - before - 0.0005)
    stop.set()
    worker.join()
    return worst


def test_a_thread_waiting_for_the_gil_gets_it_behind_a_busy_loop_with_hand_overs() -> None:
    previous = sys.getswitchinterval()
    sys.setswitchinterval(0.001)  # as in gcs up
    try:
        worst = _worst_gil_wait_s(GilHandOver(), 1.5)
    finally:
        sys.setswitchinterval(previous)
    # Measured on 2 shared cores at load 2: worst ~10 ms with hand-overs, 140-250 ms without them.
    assert worst < 0.1, f"the waiting thread waited {worst * 1e3:.0f} ms for the GIL"
