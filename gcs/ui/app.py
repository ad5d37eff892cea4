"""The viser server of the operator UI: scene + panel, scene clicks -> goals, station events -> notifications.

An agent's status reason (link lost, mocap dropout: holding, vehicle failsafe, ...) shows in
its row of the status table and, when it appears or changes, as a notification.
"""

from __future__ import annotations

import re
from collections import deque

import numpy as np
import viser

from gcs.api.context import Context
from gcs.station.snapshot import take_snapshot
from gcs.ui.manoeuvre_view import ManoeuvrePanel
from gcs.ui.panel import ControlPanel
from gcs.ui.scene import SceneView
from gcs.ui.twin_view import TwinGhosts, TwinPanel

PANEL_EVERY_TICKS = 6
"""The status panel and plot are refreshed every this many UI ticks (5 Hz at 30 Hz)."""
PLANS_EVERY_TICKS = 15
"""Planned paths are redrawn every this many UI ticks (2 Hz at 30 Hz)."""
LABELS_EVERY_TICKS = 3
"""Agent labels (one message each) follow every this many UI ticks (10 Hz at 30 Hz)."""
NOTICE_HISTORY = 100
_DURATION = re.compile(r"\d+(\.\d+)? s\b")
"""Running durations in status reasons ("no heartbeat for 1.6 s"): a change of one is not news."""


def ray_plane_intersection(
    origin: tuple[float, float, float], direction: tuple[float, float, float], height_m: float
) -> tuple[float, float, float] | None:
    """Where a click ray meets the horizontal plane z = height_m [m], or None if it points away."""
    o, d = np.asarray(origin, dtype=float), np.asarray(direction, dtype=float)
    if abs(d[2]) < 1e-9:
        return None
    t = (height_m - o[2]) / d[2]
    if t <= 0.0:
        return None
    point = o + t * d
    return (float(point[0]), float(point[1]), float(height_m))


class OperatorUi:
    """Starts viser on host:port (it moves to the next free port if busy: read `url`).

    Args:
        ctx: the running server's context.
        host: bind address.
        port: preferred port.
    """

    def __init__(self, ctx: Context, *, host: str, port: int) -> None:
        self.ctx = ctx
        station = ctx.station
        self.server = viser.ViserServer(host=host, port=port, label="gcs operator", verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        bounds = station.world.bounds
        center = 0.5 * (bounds.min_m + bounds.max_m)
        # From behind the start side (west), looking along the flight direction.
        start = station.world.start_region.center_m if station.world.start_region is not None else center
        self.server.initial_camera.position = (float(start[0]) - 3.0, float(start[1]) - 9.0, 7.0)
        self.server.initial_camera.look_at = (float(center[0]) - 3.0, float(center[1]), 0.0)
        self.scene = SceneView(self.server.scene, station.world, station.registry)
        self.panel = ControlPanel(
            self.server.gui,
            station.registry,
            ctx.dispatcher,
            ctx.clock,
            ctx.planners(),
            ctx.controllers(),
            station.planner_name,
            station.controller_name,
            station.ground_z_m + station.flight.settings.takeoff_height_m,
        )
        self.manoeuvres = ManoeuvrePanel(self.server.gui, ctx.dispatcher, ctx.clock, self.panel.selected_ids)
        twins = ctx.twins
        self.ghosts = TwinGhosts(self.server.scene)
        self.twin_panel = TwinPanel(self.server.gui, station.registry, twins.resync_interval_s if twins else None)
        self.server.scene.on_click()(self._on_click)
        self._tick = 0
        self._event_serial = station.event_serial
        self._reasons: tuple[str, ...] = ()
        self.notices: deque[tuple[str, str]] = deque(maxlen=NOTICE_HISTORY)
        """(title, text) of the latest notifications shown to every client (newest last)."""

    def _on_click(self, event: viser.SceneClickEvent) -> None:
        if not self.panel.click_goal.value:
            return
        point = ray_plane_intersection(event.ray_origin, event.ray_direction, float(self.panel.height.value))
        if point is None:
            event.client.add_notification("No goal", "the click ray does not meet the goal plane", auto_close_seconds=4)
            return
        self.panel.send_goal(point, event.client)

    def render(self) -> None:
        """One UI tick on the server loop: latest state wins, everything in one atomic batch."""
        station = self.ctx.station
        snap = take_snapshot(station)
        with self.server.atomic():
            self.scene.update(snap, labels=self._tick % LABELS_EVERY_TICKS == 0)
            twins = self.ctx.twins.snapshots() if self.ctx.twins is not None else []
            self.ghosts.update(twins)
            if self._tick % PANEL_EVERY_TICKS == 0:
                self.panel.update(snap)
                self.twin_panel.update(snap.time_s, twins)
            if self._tick % PLANS_EVERY_TICKS == 0:
                self.scene.update_plans([station.preview(i) for i in range(station.registry.count)])
        self._notify_events()
        if self._tick % PANEL_EVERY_TICKS == 0:
            self._notify_reasons(snap.reasons)
        self._tick += 1

    def _notify(self, title: str, text: str) -> None:
        """A warning notification to every connected client, kept in `notices`."""
        self.notices.append((title, text))
        for client in self.server.get_clients().values():
            client.add_notification(title, text, color="orange", auto_close_seconds=8.0)

    def _notify_reasons(self, reasons: tuple[str, ...]) -> None:
        """A notification for every agent whose status reason appeared or changed (why it holds, ...)."""
        previous = self._reasons if len(self._reasons) == len(reasons) else ("",) * len(reasons)
        self._reasons = reasons
        for index, (reason, before) in enumerate(zip(reasons, previous, strict=True)):
            if reason and _DURATION.sub("", reason) != _DURATION.sub("", before):
                agent = self.ctx.station.registry.agents[index]
                self._notify(f"Agent {agent.agent_id}", reason)

    def _notify_events(self) -> None:
        station = self.ctx.station
        new = station.event_serial - self._event_serial
        if new <= 0:
            return
        self._event_serial = station.event_serial
        events = list(station.events)[-min(new, 3):]
        for event in events:
            if event.level in ("warning", "error") and not event.text.startswith("cannot"):
                self._notify(event.level.capitalize(), event.text)

    def stop(self) -> None:
        self.server.stop()
