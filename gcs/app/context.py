"""`ServerContext`: the running server's parts, as the operator interfaces see them (`gcs.api.context.Context`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs.app.assembly import Assembly, available_planners
from gcs.control.registry import available_controllers
from gcs.observers.twins import TwinSet
from gcs.station.commands import CommandDispatcher
from gcs.station.scheduler import CpuMeter, PeriodicLoop
from gcs.station.station import Station


@dataclass
class ServerContext:
    """The running server's parts.

    Attributes:
        assembly: station and scheduler.
        dispatcher: the one command path.
        token: bearer token required for control actions.
        clock: monotonic clock [s].
        cpu: process CPU meter.
        ui_loop: the UI loop, when the UI runs.
        urls: printed addresses ("ui", "rest", "docs").
    """

    assembly: Assembly
    dispatcher: CommandDispatcher
    token: str
    clock: Callable[[], float] = time.monotonic
    cpu: CpuMeter = field(default_factory=CpuMeter)
    ui_loop: PeriodicLoop | None = None
    urls: dict[str, str] = field(default_factory=dict)
    faults: list[str] = field(default_factory=list)
    recording_health: Callable[[], dict[str, Any]] | None = None
    """The session recorder's state (path, messages, dropped, write error), when recording."""

    @property
    def station(self) -> Station:
        return self.assembly.station

    @property
    def twins(self) -> TwinSet | None:
        return self.assembly.twins

    def planners(self) -> list[str]:
        return available_planners()

    def controllers(self) -> list[str]:
        return available_controllers()

    def health(self) -> dict[str, Any]:
        """Loop rates, overruns, lateness, CPU and counters."""
        scheduler = self.assembly.scheduler
        elapsed = scheduler.elapsed_s()
        loops = [stats.summary(elapsed) for stats in (scheduler.physics, scheduler.control, scheduler.planning)]
        station = self.station
        planning = loops[2]
        # A planning tick that found the previous (threaded) update still running is a missed deadline.
        planning["overruns"] = int(planning["overruns"]) + station.planning_skipped
        planning["skipped"] = station.planning_skipped
        planning["overrun_fraction"] = int(planning["overruns"]) / max(int(planning["ticks"]), 1)
        updates = np.array(station.planning_update_s) * 1e3
        planning["update_p50_ms"] = float(np.percentile(updates, 50)) if updates.size else 0.0
        planning["update_max_ms"] = float(updates.max()) if updates.size else 0.0
        if self.ui_loop is not None:
            loops.append(self.ui_loop.stats.summary(self.ui_loop.elapsed_s()))
        return {
            "status": "fault" if self.faults else (
                "ok" if all(float(loop["overrun_fraction"]) <= 0.01 for loop in loops) else "degraded"
            ),
            "faults": list(self.faults),
            "uptime_s": elapsed,
            "station_time_s": station.time_s,
            "station_lag_s": elapsed - station.time_s if scheduler.started else 0.0,
            "cpu_percent": self.cpu.sample(),
            "loops": loops,
            "agents": station.registry.count,
            "planner": station.planner_name,
            "controller": station.controller_name,
            "planner_errors": station.planner_errors,
            "collisions": station.collision_count,
            "backends": station.fleet.health(),
            "recording": self.recording_health() if self.recording_health is not None else {"enabled": False},
        }
