"""The manoeuvre controls of the operator UI: a manoeuvre dropdown, its parameters (JSON) and Start.

Start builds the same `OperatorCommand(Command.MANOEUVRE)` as POST /api/swarm/manoeuvre for the
panel's selection and hands it to the dispatcher; refusals (not hovering, outside the geofence,
unknown parameter) come back as a notification to the client that clicked. E-STOP stays the
panel's red button.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import viser

from gcs.agents.state_machine import Command
from gcs.station.commands import CommandDispatcher, CommandResult, OperatorCommand
from gcs.station.manoeuvres import FACTORIES, ManoeuvreRequest

DEFAULT_MANOEUVRE = "circle"
DEFAULT_PARAMS = {"circle": '{"speed_m_s": 1.0, "radius_m": 0.8, "laps": 2}'}
NOTIFY_S = 8.0


class ManoeuvrePanel:
    """A GUI folder "Identification manoeuvres" for the agents `selected_ids()` returns."""

    def __init__(
        self, gui: viser.GuiApi, dispatcher: CommandDispatcher, clock: Callable[[], float],
        selected_ids: Callable[[], tuple[int, ...] | None],
    ) -> None:
        self.dispatcher, self.clock, self.selected_ids = dispatcher, clock, selected_ids
        with gui.add_folder("Identification manoeuvres", expand_by_default=False):
            self.name = gui.add_dropdown("Manoeuvre", list(FACTORIES), initial_value=DEFAULT_MANOEUVRE)
            self.params = gui.add_text("Parameters (JSON)", DEFAULT_PARAMS[DEFAULT_MANOEUVRE])
            self.name.on_update(lambda _: self._default_params())
            self.start = gui.add_button("Start manoeuvre", icon=viser.Icon.PLAYER_PLAY,
                                        hint="fly it on the selection (hovering agents); E-STOP stops it")
            self.start.on_click(self._on_start)

    def _default_params(self) -> None:
        self.params.value = DEFAULT_PARAMS.get(self.name.value, "{}")  # type: ignore[misc]  # viser has a setter

    def command(self) -> OperatorCommand:
        """The command for the current choice (ValueError for parameters that are not a JSON object)."""
        try:
            params = json.loads(self.params.value or "{}")
        except json.JSONDecodeError as error:
            raise ValueError(f"parameters are not valid JSON: {error}") from None
        if not isinstance(params, dict):
            raise ValueError('parameters must be a JSON object, e.g. {"speed_m_s": 1.0}')
        return OperatorCommand(Command.MANOEUVRE, self.selected_ids(), source="ui", received_at_s=self.clock(),
                               manoeuvre=ManoeuvreRequest(self.name.value, params))

    def _on_start(self, event: viser.GuiEvent) -> None:
        client = event.client
        try:
            command = self.command()
        except ValueError as error:
            if client is not None:
                client.add_notification("Manoeuvre", str(error), color="red", auto_close_seconds=NOTIFY_S)
            return
        future = self.dispatcher.submit_threadsafe(command)
        future.add_done_callback(lambda done: _report(done.result(), client))


def _report(result: CommandResult, client: Any) -> None:
    if client is None:
        return
    if result.error is not None or result.refused:
        client.add_notification("Manoeuvre refused", result.message, color="red", auto_close_seconds=NOTIFY_S)
    else:
        client.add_notification("Manoeuvre", result.message, auto_close_seconds=4.0)
