"""Where the planner runs: inline (tests, headless) or in its own process (the server).

A long replan (a map build, A* for many agents) must never block physics, control or an
e-stop, and a planner thread would still hold the GIL for tens of milliseconds at a time.
`ProcessPlannerRunner` keeps the planner in a child process: each update returns the
PlanUpdate plus the references sampled at the control rate over a horizon and a preview
path per agent, and `sample(t)` reads (interpolates) that table in the server process.
Both runners have the same three calls; results are polled, never awaited, by the loop.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import multiprocessing.connection
import os
import queue
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.planning.base import Planner, PlanningInput, PlanUpdate
from gcs.types import TrajectorySample

PlannerMaker = Callable[[], Planner]
PLANNER_NICENESS = 10
"""Added niceness of the planner process (lower CPU priority than the server's loops)."""
UPDATE_BUDGET_S = 0.06
"""Wall-time budget of one planner update in the process runner [s]: 60 % of the 10 Hz planning
period, the rest left for tabulating the references and the pipe (`Planner.set_update_budget`)."""


@dataclass(frozen=True, slots=True)
class PlanTable:
    """References sampled at times t0 + k dt (k = 0..K-1) and the previews per agent.

    Attributes:
        t0_s: time of the first sample [s].
        dt_s: spacing of the samples [s].
        reference: every field of the planner's references (jerk included), arrays (K, N, ...).
        previews: each agent's planned path (P, 3) [m], for drawing.
    """

    t0_s: float
    dt_s: float
    reference: TrajectorySample
    previews: tuple[np.ndarray, ...]

    def sample(self, time_s: float) -> TrajectorySample:
        """Linear interpolation between the two samples around `time_s`; the last one is held beyond."""
        table = self.reference
        u = (time_s - self.t0_s) / self.dt_s
        last = table.position.shape[0] - 1
        if u >= last:
            return TrajectorySample.hold(table.position[last], table.yaw[last])
        k = int(np.clip(np.floor(u), 0, last - 1)) if last > 0 else 0
        w = float(np.clip(u - k, 0.0, 1.0))
        k1 = min(k + 1, last)
        return table.map(lambda a: (1.0 - w) * a[k] + w * a[k1])


def tabulate(planner: Planner, t0_s: float, dt_s: float, steps: int, count: int) -> PlanTable:
    """The planner's references at t0 + k dt (k < steps) and its previews, each in one vectorized call."""
    samples = planner.sample_times(t0_s + dt_s * np.arange(steps))
    per_agent = (steps, count)
    reference = dataclasses.replace(
        samples,
        yaw=np.broadcast_to(samples.yaw, per_agent).copy(),
        yaw_rate=np.broadcast_to(samples.yaw_rate, per_agent).copy(),
    )
    return PlanTable(t0_s=t0_s, dt_s=dt_s, reference=reference, previews=planner.previews(count))


class InlinePlannerRunner:
    """The planner in the caller's thread: `submit` plans at once."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self._result: PlanUpdate | BaseException | None = None
        self.last_update_s = 0.0

    @property
    def busy(self) -> bool:
        return False

    def submit(self, inputs: PlanningInput) -> None:
        start = time.perf_counter()
        try:
            self._result = self.planner.update(inputs)
        except Exception as error:
            self._result = error
        self.last_update_s = time.perf_counter() - start

    def poll(self) -> PlanUpdate | BaseException | None:
        """The finished update (or the planner's exception) since the last poll, else None."""
        result, self._result = self._result, None
        return result

    def sample(self, time_s: float) -> TrajectorySample:
        return self.planner.sample(time_s)

    def preview(self, agent: int) -> np.ndarray:
        return self.planner.preview(agent)

    def close(self) -> None:
        """Nothing to release."""


def _worker(
    connection: multiprocessing.connection.Connection,
    make: PlannerMaker,
    horizon: tuple[float, int],
    budget_s: float | None = UPDATE_BUDGET_S,
    radius_m: np.ndarray | None = None,
) -> None:
    # Ctrl-C (and a SIGTERM sent to the group, as `timeout` and service managers do) reaches this
    # process too; the server shuts it down itself (or it ends when the pipe closes), so that the
    # server's own orderly shutdown does not first report "the planner process has exited".
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # Planning yields the CPU to the server's physics and control loops when they compete for it.
    with contextlib.suppress(OSError):
        os.nice(PLANNER_NICENESS)
    planner = make()  # compiles or loads the planner's kernels here, before "ready"
    planner.set_update_budget(budget_s)
    if radius_m is not None:
        planner.prepare(radius_m)  # and builds what its first update needs
    dt_s, steps = horizon
    connection.send(("ready", None))
    while True:
        try:
            message = connection.recv()
        except EOFError:
            return
        if message is None:
            return
        inputs: PlanningInput = message
        start = time.perf_counter()
        try:
            update = planner.update(inputs)
            table = tabulate(planner, inputs.time_s, dt_s, steps, inputs.count)
            connection.send(("ok", (update, table, time.perf_counter() - start)))
        except Exception as error:
            connection.send(("error", repr(error)))


class ProcessPlannerRunner:
    """The planner in a child process (spawned); results come back with a table of references.

    Args:
        make: builds the planner in the child (must be picklable: a module-level function or partial).
        control_dt_s: spacing of the sampled references [s].
        horizon_s: how far ahead each update is sampled [s]; beyond it agents hold the last sample.
        start_timeout_s: how long to wait for the child to build its planner.
        update_budget_s: wall-time budget of one update [s] (None: unbounded); an update that
            finishes within the planning period is never skipped by the station.
        radius_m: the agents' radii (N,) [m]: the child prepares the planner for them before it
            reports ready (`Planner.prepare`); None: the first update does it.
    """

    def __init__(
        self,
        make: PlannerMaker,
        *,
        control_dt_s: float,
        horizon_s: float = 4.0,
        start_timeout_s: float = 60.0,
        update_budget_s: float | None = UPDATE_BUDGET_S,
        radius_m: np.ndarray | None = None,
    ) -> None:
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        steps = max(2, round(horizon_s / control_dt_s) + 1)
        self._process = context.Process(
            target=_worker,
            args=(child, make, (control_dt_s, steps), update_budget_s, radius_m),
            name="gcs-planner",
            daemon=True,
        )
        self._process.start()
        child.close()
        if not self._connection.poll(start_timeout_s):
            self.close()
            raise RuntimeError("the planner process did not start")
        kind, _ = self._connection.recv()
        if kind != "ready":
            raise RuntimeError("the planner process failed to start")
        self._busy = False
        self._dead = False
        self.table: PlanTable | None = None
        self.last_update_s = 0.0
        # A result (a table of references, up to megabytes for many agents) arrives in pipe-sized
        # chunks as the child writes it; a reader thread takes it so the loop never waits on recv().
        self._inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self._reader = threading.Thread(target=self._read, name="gcs-planner-reader", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                self._inbox.put(self._connection.recv())
            except (EOFError, OSError):
                self._inbox.put(("exited", None))
                return

    @property
    def busy(self) -> bool:
        return self._busy

    def submit(self, inputs: PlanningInput) -> None:
        if self._busy:
            raise RuntimeError("the planner is still busy with the previous update")
        try:
            self._connection.send(inputs)
        except (OSError, ValueError):
            self._dead = True
        self._busy = True

    def poll(self) -> PlanUpdate | BaseException | None:
        if not self._busy:
            return None
        message: tuple[str, Any] = ("exited", None)
        if not self._dead:
            try:
                message = self._inbox.get_nowait()
            except queue.Empty:
                return None
        self._busy = False
        kind, payload = message
        if kind == "exited":
            self._dead = True
            return RuntimeError("the planner process has exited; agents on a mission hold their last references")
        if kind == "error":
            return RuntimeError(str(payload))
        update, table, elapsed = payload
        self.table, self.last_update_s = table, float(elapsed)
        result: PlanUpdate = update
        return result

    def sample(self, time_s: float) -> TrajectorySample:
        if self.table is None:
            raise RuntimeError("no plan yet")
        return self.table.sample(time_s)

    def preview(self, agent: int) -> np.ndarray:
        if self.table is None or agent >= len(self.table.previews):
            return np.zeros((0, 3))
        return self.table.previews[agent]

    def close(self) -> None:
        with contextlib.suppress(OSError, ValueError):
            self._connection.send(None)
        self._process.join(timeout=2.0)
        if self._process.is_alive():
            self._process.terminate()
        self._connection.close()


PlannerRunner = InlinePlannerRunner | ProcessPlannerRunner
