"""The operator panel: E-STOP, selection, flight commands, goal input, planner/controller, status, plot.

Every action becomes an `OperatorCommand` handed to the dispatcher on the server loop
(`submit_threadsafe`; an e-stop takes the dispatcher's fast lane and runs right here in
viser's thread); refusals come back as notifications to the client that clicked.
Status and plot are rebuilt at a few Hz and only re-sent when their content changed.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from gcs.agents.registry import AgentRegistry
from gcs.agents.state_machine import Command
from gcs.station.commands import CommandDispatcher, CommandResult, OperatorCommand
from gcs.station.snapshot import StationSnapshot

ALL = "All agents"
PHYSICAL = "Physical agents"
VIRTUAL = "Virtual agents"
STATUS_ROWS = 24
"""Agents listed in the status table (the rest are summarised by state)."""
PLOT_WINDOW_S = 20.0
PLOT_POINTS = 200


class ControlPanel:
    """GUI controls for all clients; callbacks run in viser's threads and only submit commands."""

    def __init__(
        self,
        gui: viser.GuiApi,
        registry: AgentRegistry,
        dispatcher: CommandDispatcher,
        clock: Callable[[], float],
        planners: list[str],
        controllers: list[str],
        planner: str,
        controller: str,
        default_height_m: float,
    ) -> None:
        self.registry, self.dispatcher, self.clock = registry, dispatcher, clock
        self.estop = gui.add_button("E-STOP", color="red", icon=viser.Icon.ALERT_OCTAGON, hint="motors off now")
        self.estop.on_click(self._on_estop)
        options = [ALL, PHYSICAL, VIRTUAL, *(f"{a.agent_id} {a.name}" for a in registry.agents)]
        self.selection = gui.add_dropdown("Selection", options, initial_value=ALL)
        with gui.add_folder("Flight"):
            buttons = gui.add_button_group("Commands", ("Arm", "Take off", "Land", "Disarm"))
            buttons.on_click(self._on_flight_button)
            self.goal = gui.add_vector3("Goal [m]", (0.0, 0.0, default_height_m), step=0.1)
            self.goal_button = gui.add_button("Go to goal", icon=viser.Icon.TARGET)
            self.goal_button.on_click(lambda event: self._send(Command.GOAL, event, _point(self.goal.value)))
            self.click_goal = gui.add_checkbox("Click in scene sets goal", True)
            self.height = gui.add_number("Goal height [m]", default_height_m, min=0.3, max=20.0, step=0.1)
        with gui.add_folder("Planning and control", expand_by_default=False):
            self.planner = gui.add_dropdown("Planner", planners, initial_value=planner)
            self.planner.on_update(
                lambda event: self._select(self.dispatcher.select_planner, self.planner.value, event)
            )
            self.controller = gui.add_dropdown("Controller", controllers, initial_value=controller)
            self.controller.on_update(
                lambda event: self._select(self.dispatcher.select_controller, self.controller.value, event)
            )
        with gui.add_folder("Status"):
            self.summary = gui.add_markdown("")
            self.table = gui.add_markdown("")
        with gui.add_folder("Altitude and tracking error"):
            self._times: deque[float] = deque(maxlen=PLOT_POINTS)
            self._altitude: deque[float] = deque(maxlen=PLOT_POINTS)
            self._error: deque[float] = deque(maxlen=PLOT_POINTS)
            empty = np.zeros(1)
            self.plot = gui.add_uplot(
                (empty, empty, empty),
                (
                    {"label": "t [s]"},
                    {"label": "mean altitude [m]", "stroke": "#28beff", "width": 2},
                    {"label": "max tracking error [m]", "stroke": "#ff7a1e", "width": 2},
                ),
                title="selection",
                scales={"x": {"time": False}},
                aspect=1.6,
            )
        self._summary_text = self._table_text = ""

    # -- actions -----------------------------------------------------------------------------
    def selected_ids(self) -> tuple[int, ...] | None:
        value = self.selection.value
        if value == ALL:
            return None
        if value == PHYSICAL:
            return tuple(a.agent_id for a in self.registry.agents if a.kind == "physical")
        if value == VIRTUAL:
            return tuple(a.agent_id for a in self.registry.agents if a.kind == "virtual")
        return (int(value.split(" ", 1)[0]),)

    async def _on_estop(self, event: viser.GuiEvent) -> None:
        # Async: runs on viser's loop without a thread-pool hop; the dispatcher's fast lane turns the
        # motors off right here, without waiting for the server loop.
        self._send(Command.ESTOP, event)

    def _on_flight_button(self, event: viser.GuiEvent) -> None:
        command = {"Arm": Command.ARM, "Take off": Command.TAKEOFF, "Land": Command.LAND, "Disarm": Command.DISARM}
        self._send(command[event.target.value], event)

    def send_goal(self, goal_m: tuple[float, float, float], client: Any) -> None:
        self.goal.value = goal_m  # type: ignore[misc]  # viser's value has a setter mypy does not see
        self._submit(OperatorCommand(Command.GOAL, self.selected_ids(), goal_m, None, "ui", self.clock()), client)

    def _send(self, command: Command, event: viser.GuiEvent, goal: tuple[float, float, float] | None = None) -> None:
        self._submit(OperatorCommand(command, self.selected_ids(), goal, None, "ui", self.clock()), event.client)

    def _submit(self, command: OperatorCommand, client: Any) -> None:
        future = self.dispatcher.submit_threadsafe(command)
        future.add_done_callback(lambda done: self._report(done.result(), client))

    def _select(self, select: Callable[[str], Any], name: str, event: viser.GuiEvent) -> None:
        if self.dispatcher.loop is None:
            return
        future = asyncio.run_coroutine_threadsafe(select(name), self.dispatcher.loop)

        def done(result: Any) -> None:
            error = result.exception()
            if error is not None and event.client is not None:
                event.client.add_notification("Rejected", str(error), color="red", auto_close_seconds=8.0)

        future.add_done_callback(done)

    @staticmethod
    def _report(result: CommandResult, client: Any) -> None:
        if client is None:
            return
        refused = result.refused
        if refused:
            body = "\n".join(o.reason or "" for o in refused[:6])
            more = f"\n... and {len(refused) - 6} more" if len(refused) > 6 else ""
            title = f"{result.command}: refused" if result.error else f"{result.command}: partly refused"
            client.add_notification(title, body + more, color="red", auto_close_seconds=8.0)

    # -- status ------------------------------------------------------------------------------
    def update(self, snap: StationSnapshot) -> None:
        """Status table and plot (call at a few Hz)."""
        ids = self.selected_ids()
        rows = np.arange(self.registry.count) if ids is None else np.array([self.registry.index_of(i) for i in ids])
        self._times.append(snap.time_s)
        self._altitude.append(float(np.mean(snap.position_m[rows, 2])))
        self._error.append(float(np.max(snap.tracking_error_m[rows])))
        self.plot.data = (np.array(self._times), np.array(self._altitude), np.array(self._error))
        labels, counts = np.unique([snap.state_label(i) for i in range(snap.states.shape[0])], return_counts=True)
        summary = f"**t = {snap.time_s:.1f} s** · " + " · ".join(
            f"{label}: {count}" for label, count in zip(labels, counts, strict=True)
        )
        if snap.colliding.any():
            summary += f" · **colliding: {int(snap.colliding.sum())}**"
        lines = ["| id | kind | state | x, y, z [m] | speed | link |", "|---|---|---|---|---|---|"]
        for index in rows[:STATUS_ROWS]:
            agent = self.registry.agents[index]
            x, y, z = snap.position_m[index]
            link = "ok" if snap.link_ok[index] else "LOST"
            reason = snap.reasons[index] if index < len(snap.reasons) else ""
            if reason:
                link += f" ({reason})"
            motors = " (off)" if snap.motors_off[index] else ""
            lines.append(
                f"| {agent.agent_id} | {agent.kind} | {snap.state_label(index)}{motors} | "
                f"{x:.1f}, {y:.1f}, {z:.1f} | {snap.speed_m_s[index]:.1f} | {link} |"
            )
        if rows.size > STATUS_ROWS:
            lines.append(f"| ... | {rows.size - STATUS_ROWS} more | | | | |")
        table = "\n".join(lines)
        if summary != self._summary_text:
            self.summary.content = self._summary_text = summary
        if table != self._table_text:
            self.table.content = self._table_text = table


def _point(values: Any) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in values)
    return (x, y, z)
