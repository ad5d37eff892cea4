"""Re-run: a recorded session's operator commands, at their recorded times, flown again headless.

The recorded config (`/gcs/config`) rebuilds the same world and swarm; the planner and/or
controller can be swapped. The station runs on a simulated clock (`FixedRateScheduler.run_steps`,
as fast as it computes, planner inline) and every command is executed at the physics step
it was executed at in the recording, so the command sequence is replayed identically.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.agents.state_machine import Command
from gcs.app.assembly import build
from gcs.app.settings import ServerSettings
from gcs.observers.recording_tap import SessionTap, command_payload, result_payload
from gcs.recording import schemas
from gcs.recording.reader import RecordingError, SessionData, read_session
from gcs.recording.recorder import SessionRecorder
from gcs.recording.session_metrics import FlownTrack, goals_from_commands, track_metrics
from gcs.station.commands import OperatorCommand
from gcs.station.station import Station


@dataclass(frozen=True)
class TimedCommand:
    """A recorded command: station time [s], where it came from, and its payload (`tap.command_payload`)."""

    time_s: float
    source: str
    command: dict[str, Any]


def recorded_commands(data: SessionData) -> list[TimedCommand]:
    return [TimedCommand(t, p["source"], p["command"]) for t, p in data.messages.get(schemas.COMMANDS, [])]


def command_from_payload(payload: dict[str, Any], source: str = "test") -> OperatorCommand:
    """The inverse of `gcs.observers.recording_tap.command_payload` (ValueError for what cannot be re-sent)."""
    name = str(payload.get("command", ""))
    try:
        command = Command[name.upper()]
    except KeyError:
        raise ValueError(f"recorded command {name!r} cannot be re-run") from None
    agents = payload.get("agent_ids")
    goal = payload.get("goal_m")
    return OperatorCommand(
        command,
        agent_ids=None if agents is None else tuple(int(a) for a in agents),
        goal_m=None if goal is None else (float(goal[0]), float(goal[1]), float(goal[2])),
        spacing_m=payload.get("spacing_m"),
        source="cli" if source not in ("rest", "ui", "cli", "test", "benchmark") else source,  # type: ignore[arg-type]
    )


@dataclass
class RerunResult:
    """A re-run: the settings flown, the commands executed (time, payload, result) and the track."""

    settings: ServerSettings
    executed: list[tuple[float, dict[str, Any], dict[str, Any]]]
    track: FlownTrack
    skipped: list[str]


class _Track:
    """Positions after every control tick (a station tap)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.position: list[np.ndarray] = []

    def after_physics(self, station: Station) -> None:
        pass

    def after_control(self, station: Station, time_s: float) -> None:
        self.t.append(time_s)
        self.position.append(station.telemetry.state.position.copy())


def fly(
    settings: ServerSettings, commands: list[TimedCommand], duration_s: float, *, record_to: Path | None = None
) -> RerunResult:
    """Fly `commands` at their times for `duration_s` of station time on a simulated clock.

    Args:
        settings: what to build (the UI and the recording settings are ignored).
        commands: operator commands and planner/controller selections with their station times.
        duration_s: station time to fly [s].
        record_to: also record the run as a session file.
    """
    steps = {"now": 0}
    executed: list[tuple[float, dict[str, Any], dict[str, Any]]] = []
    skipped: list[str] = []
    track = _Track()
    with build(settings, clock=lambda: steps["now"] * (1.0 / settings.rates.physics_hz)) as assembly:
        station, scheduler = assembly.station, assembly.scheduler
        tap = None
        if record_to is not None:
            tap = SessionTap(SessionRecorder(record_to), state_rate_hz=settings.recording.state_rate_hz)
            assembly.on_close(tap.close)
            tap.start(station, settings.model_dump(mode="json"))
            station.tap_every_steps = max(1, round(settings.rates.physics_hz / settings.recording.state_rate_hz))
            station.taps.append(tap)
        station.taps.append(track)
        station.control(0.0)  # as the server does before its clock starts
        track.t.clear()
        track.position.clear()
        for item in sorted(commands, key=lambda c: c.time_s):
            target = min(round(item.time_s / scheduler.dt), round(duration_s / scheduler.dt))
            if target > scheduler.steps:
                scheduler.run_steps(target - scheduler.steps)
                steps["now"] = scheduler.steps
            _execute(station, item, executed, skipped, tap)
        end = round(duration_s / scheduler.dt)
        if end > scheduler.steps:
            scheduler.run_steps(end - scheduler.steps)
    ids = [str(i) for i in station.registry.ids]
    goal, given = goals_from_commands([(t, {"command": c, "result": r}) for t, c, r in executed], ids)
    flown = FlownTrack(np.array(track.t), np.array(track.position), goal, given, station.registry.radius_m.copy())
    return RerunResult(settings, executed, flown, skipped)


def _execute(station: Station, item: TimedCommand, executed: list[Any], skipped: list[str],
             tap: SessionTap | None) -> None:
    name = str(item.command.get("command", ""))
    if name in ("select_planner", "select_controller"):
        if item.command.get("skip"):
            skipped.append(f"{item.time_s:.2f} s {name} {item.command['name']} (overridden)")
            return
        select = station.select_planner if name == "select_planner" else station.select_controller
        try:
            select(str(item.command["name"]))
            result: dict[str, Any] = {"error": None, "message": item.command["name"]}
        except ValueError as error:
            result = {"error": str(error), "message": str(error)}
        executed.append((station.time_s, dict(item.command), result))
        return
    try:
        command = command_from_payload(item.command, item.source)
    except ValueError as error:
        skipped.append(f"{item.time_s:.2f} s: {error}")
        return
    outcome = station.execute(command)
    if tap is not None:
        tap.command_done(command, outcome)
    executed.append((station.time_s, command_payload(command), result_payload(outcome)))


def rerun_session(
    path: str | Path, *, planner: str | None = None, controller: str | None = None, record_to: Path | None = None
) -> tuple[SessionData, RerunResult]:
    """Re-fly a recorded session with another planner and/or controller (None: the recorded one)."""
    data = read_session(path)
    configs = data.payloads(schemas.CONFIG)
    if not configs:
        raise RecordingError(f"{data.path}: no config recorded; cannot rebuild the session")
    config = dict(configs[-1])
    config.update(ui=False, recording={**config.get("recording", {}), "enabled": False, "path": None})
    for key, value in (("planner", planner), ("controller", controller)):
        if value is not None:
            config[key] = value
            config[f"{key}_config"] = None
    settings = ServerSettings.model_validate(config)
    commands = recorded_commands(data)
    for item in commands:  # a chosen planner/controller stays chosen for the whole re-run
        kind = str(item.command.get("command", "")).removeprefix("select_")
        if (kind == "planner" and planner) or (kind == "controller" and controller):
            item.command["skip"] = True
    duration = float(data.states().t[-1])
    return data, fly(settings, commands, duration, record_to=record_to)


def recorded_track(data: SessionData) -> FlownTrack:
    """The recorded run as a track (states channel, goals from the recorded command results)."""
    states = data.states()
    meta = data.agents()
    goal, given = goals_from_commands(data.messages.get(schemas.COMMANDS, []), list(states.ids))
    return FlownTrack(states.t, states.position, goal, given, np.asarray(meta["radius"], dtype=float))


def compare(data: SessionData, result: RerunResult) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Metrics of the recorded run and of the re-run, per agent, in the recorded world."""
    from gcs.virtual_world.world_file import load_world

    world = load_world(result.settings.world)
    tolerance = result.settings.flight.arrival_tolerance_m
    return (track_metrics(recorded_track(data), world, tolerance),
            track_metrics(result.track, world, tolerance))
