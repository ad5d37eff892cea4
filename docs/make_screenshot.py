"""Regenerate docs/images/ui.png: the default demo mid-flight, seen in headless Debian chromium.

Run: .venv/bin/python docs/make_screenshot.py
"""

from __future__ import annotations

import time
from pathlib import Path

import httpx

from gcs.app.server import BackgroundServer
from gcs.app.settings import ServerSettings
from tests.integration.browser_helpers import browser_page
from tests.integration.server_helpers import free_port

OUT = Path(__file__).resolve().parent / "images" / "ui.png"


def main() -> None:
    settings = ServerSettings(rest_port=0, viser_port=free_port(), token="docs")
    with BackgroundServer(settings, timeout_s=90.0) as server, httpx.Client(
        base_url=server.rest_url, headers={"Authorization": "Bearer docs"}, timeout=30.0
    ) as http, browser_page(1600, 950) as page:
        page.goto(server.ui_url)
        page.get_by_role("button", name="E-STOP").wait_for(state="visible", timeout=30_000)
        http.post("/api/swarm/arm").raise_for_status()
        http.post("/api/swarm/takeoff").raise_for_status()
        time.sleep(5.0)
        http.post("/api/swarm/goal", json={"position_m": [2.0, 0.0, 1.8]}).raise_for_status()
        time.sleep(3.0)
        close = page.locator(".mantine-Notification-closeButton")  # the "software WebGL" hint
        for index in range(close.count()):
            close.nth(index).click()
        OUT.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(OUT))
        print(OUT)


if __name__ == "__main__":
    main()
