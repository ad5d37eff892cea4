"""`RealTimeLoop`: a thread that calls one function at a fixed rate on absolute deadlines.

The link's setpoint scheduler and the PX4 emulator's control loop are both one.

It runs on the real monotonic clock (it sleeps until its deadlines); what it calls keeps its
own clock. Absolute deadlines keep the average rate exact; only a loop far behind restarts them.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable

log = logging.getLogger(__name__)

LATE_RESYNC_PERIODS = 5
"""A loop more than this many periods late restarts its deadlines instead of bursting (default)."""
REALTIME_PRIORITY = 50
"""SCHED_FIFO priority of the thread when `realtime_priority` is on."""
JOIN_TIMEOUT_S = 2.0


class RealTimeLoop:
    """Calls `tick()` every `period_s` [s] in a daemon thread named `name` until `close`.

    Args:
        tick: the work of one period (exceptions propagate and end the thread).
        period_s: the period [s].
        name: the thread's name.
        realtime_priority: run the thread with SCHED_FIFO (Linux, needs CAP_SYS_NICE); ignored if refused.
        resync_periods: a loop more than this many periods late restarts its deadlines.
    """

    def __init__(
        self,
        tick: Callable[[], None],
        period_s: float,
        *,
        name: str,
        realtime_priority: bool = False,
        resync_periods: int = LATE_RESYNC_PERIODS,
    ) -> None:
        self._tick = tick
        self.period_s = period_s
        self.name = name
        self.realtime_priority = realtime_priority
        self.resync_periods = resync_periods
        self.overruns = 0
        """Periods that began more than one period late."""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
            self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=JOIN_TIMEOUT_S)

    def _run(self) -> None:
        if self.realtime_priority and hasattr(os, "sched_setscheduler"):
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
            except OSError:
                log.warning("real-time priority refused; %s runs at normal priority", self.name)
        period = self.period_s
        next_tick = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now < next_tick:
                time.sleep(next_tick - now)
                continue
            late_s = now - next_tick
            if late_s > period:
                self.overruns += 1
            next_tick = now + period if late_s > self.resync_periods * period else next_tick + period
            self._tick()
