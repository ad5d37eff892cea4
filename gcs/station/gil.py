"""Hand-over points: the busy server loop lets a thread waiting for the GIL (the e-stop lane) have it.

CPython's switch interval (`sys.setswitchinterval`, 1 ms in `gcs up`) is meant to bound how
long a thread waits for the GIL: a waiter that times out asks the holder to drop it. But the
holder's own brief releases defeat that: numpy releases the GIL inside every ufunc loop over
more than 500 elements, each release wakes the waiter, the holder takes the GIL back within
microseconds, and the woken waiter, finding it taken, starts a fresh interval — so it never
times out and waits until the holder really blocks. The server loop's physics, twins and
collision checks make such releases every few tens of microseconds, so an e-stop request
(uvicorn's thread) waited for whole stretches of loop work (catch-up batches of ten physics
steps and more; 5-12 ms holds measured with a probe thread, issue #4). Releasing the GIL
around a system call every `every_s` of loop work (`time.sleep(0)`) gives the woken waiter a
window to take it (see docs/architecture.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable

HAND_OVER_EVERY_S = 0.001
"""Longest stretch of loop work [s] between two hand-overs (the switch interval of `gcs up`)."""
HAND_OVER_PAUSE_S = 0.0
"""Length of one hand-over pause [s]. 0: `time.sleep(0)` releases the GIL around a system call that returns
at once, so the loop keeps its CPU. In a two-thread test a 50 us pause gave the same waiting-thread tail
(p99 about 4 ms, against 26-59 ms without hand-overs) but cost the busy thread 15-30 % of its throughput."""


class GilHandOver:
    """Call between units of loop work; pauses for `pause_s` once `every_s` passed since the last rest.

    Args:
        every_s: work [s] allowed between pauses.
        pause_s: pause [s]; the GIL is free meanwhile.
        clock: monotonic time source [s] (wall time: the GIL is a wall-time matter).
        sleep: blocking sleep [s] that releases the GIL.
    """

    def __init__(
        self,
        every_s: float = HAND_OVER_EVERY_S,
        pause_s: float = HAND_OVER_PAUSE_S,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if every_s <= 0.0 or pause_s < 0.0:
            raise ValueError(f"every_s must be > 0 and pause_s >= 0 (got {every_s}, {pause_s})")
        self.every_s, self.pause_s = every_s, pause_s
        self.clock, self.sleep = clock, sleep
        self.pauses = 0
        """Pauses made so far (health and tests)."""
        self._rested_at = clock()

    def rested(self) -> None:
        """The loop just blocked (slept on its event loop): waiters had their turn."""
        self._rested_at = self.clock()

    def __call__(self) -> None:
        if self.clock() - self._rested_at < self.every_s:
            return
        self.sleep(self.pause_s)
        self.pauses += 1
        self._rested_at = self.clock()
