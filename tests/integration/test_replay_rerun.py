"""Replay in a real browser (scrub the timeline, the scene shows the recorded positions) and re-run."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.app.rerun import TimedCommand, compare, fly, recorded_commands, rerun_session
from gcs.app.settings import ServerSettings, SwarmGroupConfig
from gcs.recording.reader import read_session
from gcs.recording.session_metrics import METRIC_NAMES
from gcs.recording.timeline import load_timeline
from tests.integration.browser_helpers import ARTIFACTS, browser_page, chromium_available
from tests.integration.server_helpers import free_port

pytestmark = pytest.mark.integration

SCRUB_FRACTION = 0.7
"""Where on the time slider the browser clicks (fraction of its width)."""


def _command(t: float, name: str, source: str = "rest", **fields: object) -> TimedCommand:
    return TimedCommand(t, source, {"command": name, "agent_ids": None, "goal_m": None, "spacing_m": None, **fields})


COMMANDS = [
    _command(0.2, "arm"),
    _command(0.5, "takeoff"),
    _command(4.0, "goal", "ui", goal_m=[-6.0, 0.0, 1.5]),
    _command(9.0, "estop", agent_ids=[1]),
]


def _settings(planner: str) -> ServerSettings:
    return ServerSettings(world="forest", planner=planner, ui=False,
                          swarm=[SwarmGroupConfig(count=2, kind="physical"), SwarmGroupConfig(count=2)])


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """10 s flown with the pipeline planner on the simulated clock, recorded by the server's SessionTap."""
    path = tmp_path_factory.mktemp("replay") / "session.mcap"
    fly(_settings("pipeline"), COMMANDS, 10.0, record_to=path)
    return path


def test_rerun_with_another_planner_replays_the_same_commands(session: Path, tmp_path: Path) -> None:
    data, result = rerun_session(session, planner="direct", record_to=tmp_path / "rerun.mcap")
    recorded = [(round(c.time_s, 6), c.command) for c in recorded_commands(data)]
    replayed = [(round(t, 6), c) for t, c, _ in result.executed]
    assert replayed == recorded and len(recorded) == len(COMMANDS)
    again = [(round(c.time_s, 6), c.command) for c in recorded_commands(read_session(tmp_path / "rerun.mcap"))]
    assert again == recorded  # the re-run's own recording holds the identical command sequence
    assert result.settings.planner == "direct"
    mine, theirs = compare(data, result)
    assert len(mine) == len(theirs) == 4
    for metrics in (mine, theirs):
        assert all(set(METRIC_NAMES) <= set(m) for m in metrics)
        assert all(m["path_length_m"] > 1.0 for m in metrics)
    assert any(m["reached_goal"] for m in mine)
    done = subprocess.run([sys.executable, "-m", "gcs.cli", "rerun", str(session), "--controller", "pd"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "recorded:pipeline/rpt" in done.stdout and "rerun:pipeline/pd" in done.stdout
    assert "min_inter_agent_distance_m" in done.stdout


def test_timeline_of_a_cut_off_file(session: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(session.read_bytes()[: session.stat().st_size // 2])
    timeline = load_timeline(str(cut))
    assert "cut off" in timeline.notice and 0.0 < timeline.end_s < 10.0
    full = load_timeline(str(session))
    assert full.notice == "" and [e.kind for e in full.events].count("command") == 3
    assert [e.kind for e in full.events].count("estop") == 1
    frame = full.frame(9.5)
    assert frame.flight_states[1] == "estop" and np.isfinite(frame.goal_m[0]).all()


@pytest.mark.browser
@pytest.mark.skipif(not chromium_available(), reason="Debian chromium is not installed (make browser)")
def test_scrubbing_the_replay_shows_the_recorded_positions(session: Path) -> None:
    from gcs.ui.replay import ReplayUi

    timeline = load_timeline(str(session))
    ui = ReplayUi(timeline, port=free_port())
    try:
        with browser_page() as page:
            page.goto(ui.url)
            page.get_by_role("button", name="Play").wait_for(state="visible", timeout=30_000)
            page.locator('canvas[data-engine^="three"]').first.wait_for(state="visible", timeout=30_000)
            track = page.locator(".mantine-Slider-root").first
            box = track.bounding_box()
            assert box is not None
            track.click(position={"x": box["width"] * SCRUB_FRACTION, "y": box["height"] / 2})
            deadline = time.monotonic() + 10
            while (ui.shown is None or ui.shown.time_s < 1.0) and time.monotonic() < deadline:
                time.sleep(0.05)
            page.screenshot(path=str(ARTIFACTS / "browser-replay.png"))
            slider_s = float(ui.time.value)
            shown = ui.shown
            assert shown is not None
            expected_s = timeline.start_s + SCRUB_FRACTION * (timeline.end_s - timeline.start_s)
            assert abs(slider_s - expected_s) < 0.3, (slider_s, expected_s)
            # The page's number input shows the same time as the server-side slider.
            assert any(abs(float(v) - slider_s) < 0.011 for v in page.locator("input").evaluate_all(
                "els => els.map(e => e.value).filter(v => v !== '' && !isNaN(Number(v)))"))
            row = timeline.states.at(slider_s)
            drawn = np.zeros((len(timeline.registry), 3))
            for rows, handle in ui.scene._agents.values():  # what the scene sent to the browser
                drawn[rows] = handle.batched_positions
            assert shown.index == row
            assert np.allclose(drawn, timeline.states.position[row], atol=1e-6)
            assert not np.allclose(drawn, timeline.states.position[0], atol=0.1)  # not the start: it moved
    finally:
        ui.stop()
