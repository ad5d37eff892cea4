"""`gcs replay`: a recorded session in the viser view, drawn by the live view's `SceneView`.

A timeline slider, play/pause, speed 0.1x-10x and jumps to events (commands, e-stops,
collisions, lost links). A playback thread advances the time at `PLAYBACK_HZ`; every
change of time goes through `show(t)`, which draws the recorded frame at `t`.
"""

from __future__ import annotations

import threading
import time

import viser

from gcs.recording.timeline import Frame, Timeline
from gcs.ui.scene import SceneView

PLAYBACK_HZ = 30.0
"""Redraw rate while playing [Hz]."""
SPEEDS = ("0.1x", "0.25x", "0.5x", "1x", "2x", "5x", "10x")
SLIDER_STEP_S = 0.01
"""Slider resolution [s] (the recorded state period at 100 Hz)."""


class ReplayUi:
    """Serves one session on host:port (viser moves to the next free port if busy: read `url`).

    Args:
        timeline: the loaded session.
        host: bind address.
        port: preferred port.
    """

    def __init__(self, timeline: Timeline, *, host: str = "127.0.0.1", port: int = 8090) -> None:
        self.timeline = timeline
        self.server = viser.ViserServer(host=host, port=port, label="gcs replay", verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        world = timeline.world
        bounds = world.bounds
        center = 0.5 * (bounds.min_m + bounds.max_m)
        self.server.initial_camera.position = (float(center[0]) - 3.0, float(center[1]) - 12.0, 9.0)
        self.server.initial_camera.look_at = (float(center[0]), float(center[1]), 0.0)
        self._lock = threading.Lock()
        self.scene = SceneView(self.server.scene, world, timeline.registry)
        gui = self.server.gui
        name = timeline.data.path.name
        notice = timeline.notice
        gui.add_markdown(f"**Replay** `{name}`  \n{timeline.end_s - timeline.start_s:.1f} s, "
                         f"{len(timeline.registry)} agents" + (f"  \n**{notice}**" if notice else ""))
        self.time = gui.add_slider("Time [s]", min=round(timeline.start_s, 2), max=round(timeline.end_s, 2),
                                   step=SLIDER_STEP_S, initial_value=round(timeline.start_s, 2))
        self.play = gui.add_button("Play")
        self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
        labels = [f"{e.time_s:7.2f} s  {e.kind}: {e.text}" for e in timeline.events] or ["(no events)"]
        self.event = gui.add_dropdown("Event", labels, initial_value=labels[0])
        self.jump = gui.add_button("Jump to event", disabled=not timeline.events)
        self.next_event = gui.add_button("Next event", disabled=not timeline.events)
        self.status = gui.add_markdown("")
        self.playing = False
        self.shown: Frame | None = None
        self._labels = labels
        self._t = timeline.start_s
        self._from_code = False
        self.time.on_update(lambda _: self._on_slider())
        self.play.on_click(lambda _: self.toggle())
        self.jump.on_click(lambda _: self._jump(self._labels.index(self.event.value)))
        self.next_event.on_click(lambda _: self._jump_next())
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._playback, name="gcs-replay", daemon=True)
        self.show(timeline.start_s)
        self._thread.start()

    def show(self, time_s: float) -> Frame:
        """Draw the recorded frame at `time_s` (the slider's callback and the playback thread)."""
        with self._lock:
            frame = self.timeline.frame(time_s)
            if self.shown is not None and frame.index == self.shown.index:
                return frame
            with self.server.atomic():
                self.scene.draw(frame.position_m, frame.quaternion, frame.colliding, frame.goal_m, frame.flight_states)
            self.shown = frame
            self.status.content = f"t = {frame.time_s:.2f} s"
            return frame

    def toggle(self) -> None:
        self.playing = not self.playing
        self.play.label = "Pause" if self.playing else "Play"

    def _on_slider(self) -> None:
        if not self._from_code:  # the operator moved it
            self._t = float(self.time.value)
            self.show(self._t)

    def _set_time(self, time_s: float) -> None:
        """Move the slider and the view to `time_s`; the exact time is kept (the slider shows it rounded)."""
        self._t = min(max(time_s, self.timeline.start_s), self.timeline.end_s)
        self._from_code = True
        try:
            self.time.value = round(self._t, 2)  # type: ignore[misc]  # viser has a setter mypy does not see
        finally:
            self._from_code = False
        self.show(self._t)

    def _jump(self, index: int) -> None:
        if 0 <= index < len(self.timeline.events):
            self._set_time(self.timeline.events[index].time_s)

    def _jump_next(self) -> None:
        now = self.shown.time_s if self.shown is not None else self.timeline.start_s
        later = [i for i, e in enumerate(self.timeline.events) if e.time_s > now + 1e-6]
        if later:
            self.event.value = self._labels[later[0]]  # type: ignore[misc]
            self._jump(later[0])

    def _playback(self) -> None:
        period = 1.0 / PLAYBACK_HZ
        last = time.monotonic()
        while not self._stop.wait(period):
            now = time.monotonic()
            if self.playing:
                t = self._t + (now - last) * float(self.speed.value.removesuffix("x"))
                if t >= self.timeline.end_s:
                    t = self.timeline.end_s
                    self.toggle()
                self._set_time(t)
            last = now

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.server.stop()
