"""The operator UI in a real headless chromium: arm, take off, click a goal in the scene, E-STOP."""

from __future__ import annotations

import math
import time

import pytest

from gcs.app.server import BackgroundServer
from gcs.app.settings import ServerSettings
from tests.integration.browser_helpers import ARTIFACTS, browser_page, chromium_available
from tests.integration.server_helpers import TOKEN, agents, client, free_port, wait_for

pytestmark = [
    pytest.mark.browser,
    pytest.mark.integration,
    pytest.mark.skipif(not chromium_available(), reason="Debian chromium is not installed (make browser)"),
]

ESTOP_DEADLINE_S = 0.100
"""Every agent must be in estop with motors off within this time of the click [s]."""
CLICK_STAMPER = """() => {
  window.__estopClickedAt = null;
  document.addEventListener('click', (event) => {
    const button = event.target.closest('button');
    if (button && button.innerText.includes('E-STOP') && window.__estopClickedAt === null) {
      window.__estopClickedAt = Date.now();
    }
  }, true);
}"""


def test_operator_flies_the_swarm_from_the_browser() -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    settings = ServerSettings(rest_port=0, viser_port=free_port(), token=TOKEN)  # the default demo scenario
    with BackgroundServer(settings, timeout_s=90.0) as server, client(server.rest_url) as http, browser_page() as page:
        page.goto(server.ui_url)
        estop = page.get_by_role("button", name="E-STOP")
        estop.wait_for(state="visible", timeout=30_000)
        page.locator('canvas[data-engine^="three"]').first.wait_for(state="visible", timeout=30_000)

        page.get_by_role("button", name="Arm", exact=True).click()
        wait_for(http, lambda s: all(a["state"] == "armed" for a in s.values()), 10, "all armed")
        page.get_by_role("button", name="Take off").click()
        wait_for(http, lambda s: all(a["state"] == "hovering" for a in s.values()), 40, "all hovering")

        # Click in the 3D view: the server intersects the click ray with the goal-height plane.
        canvas = page.locator('canvas[data-engine^="three"]').first
        box = canvas.bounding_box()
        assert box is not None
        goal = None
        for fx, fy in ((0.45, 0.45), (0.5, 0.5), (0.4, 0.5), (0.5, 0.42), (0.55, 0.5), (0.45, 0.55)):
            canvas.click(position={"x": box["width"] * fx, "y": box["height"] * fy})
            try:
                state = wait_for(http, lambda s: all(a["goal_m"] is not None for a in s.values()), 3, "goals")
            except AssertionError:
                continue  # the point was in an obstacle or outside the fence: the UI refused it; try another
            goal = {i: a["goal_m"] for i, a in state.items()}
            break
        assert goal is not None, "no click in the scene produced a valid goal"
        assert all(g[2] == pytest.approx(1.5, abs=1e-6) for g in goal.values())
        before = {i: math.dist(a["position_m"], goal[i]) for i, a in agents(http).items()}

        def approaching(state: dict) -> bool:  # most agents at least 0.3 m nearer their goal
            closer = [i for i, a in state.items() if math.dist(a["position_m"], goal[i]) < before[i] - 0.3]
            return len(closer) > len(before) // 2

        wait_for(http, approaching, 15, f"agents moving toward their goals (start distances {before})")
        page.screenshot(path=str(ARTIFACTS / "browser-flying.png"))
        plans = {i: (a["state"], a["plan_status"]) for i, a in agents(http).items()}
        (ARTIFACTS / "browser-plans.txt").write_text(f"agent: (state, plan status) after the goal click: {plans}\n")

        # The click instant is stamped in the page (Date.now() in a capture listener, before viser's own
        # handler) and mapped onto the server's monotonic clock: same machine, same system clocks.
        page.evaluate(CLICK_STAMPER)
        wall_minus_monotonic = time.time() - time.monotonic()
        estop.click()
        state = wait_for(
            http, lambda s: all(a["state"] == "estop" and a["motors_off"] for a in s.values()), 5, "all in estop"
        )
        clicked_wall_ms = page.evaluate("() => window.__estopClickedAt")
        assert clicked_wall_ms is not None, "the page did not see the E-STOP click"
        clicked_at = clicked_wall_ms / 1e3 - wall_minus_monotonic
        latest_off = max(a["motors_off_at_s"] for a in state.values())
        latency = latest_off - clicked_at
        ui_command = next(r for r in reversed(server.ctx.dispatcher.history) if r.command == "estop")
        (ARTIFACTS / "browser-estop-latency.txt").write_text(
            f"click -> every agent's motors off: {latency * 1e3:.1f} ms\n"
            f"click -> server received the UI event: {(ui_command.received_at_s - clicked_at) * 1e3:.1f} ms\n"
            f"received -> motors off: {(latest_off - ui_command.received_at_s) * 1e3:.1f} ms\n"
        )
        assert latency <= ESTOP_DEADLINE_S, f"motors off {latency * 1e3:.1f} ms after the click"
        page.screenshot(path=str(ARTIFACTS / "browser-estop.png"))
