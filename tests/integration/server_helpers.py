"""Helpers shared by the server integration and browser tests."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from typing import Any

import httpx
import numpy as np

TOKEN = "test-token"


def free_port() -> int:
    """A TCP port that was free a moment ago on 127.0.0.1 (for viser, which needs a number)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def client(base_url: str, token: str | None = TOKEN) -> httpx.Client:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    return httpx.Client(base_url=base_url, headers=headers, timeout=30.0)


def agents(http: httpx.Client) -> dict[int, dict[str, Any]]:
    response = http.get("/api/agents")
    response.raise_for_status()
    return {a["id"]: a for a in response.json()["agents"]}


def arrival_errors_m(state: dict[int, dict[str, Any]]) -> dict[int, float]:
    """Measured position to goal [m] of every agent with a goal."""
    return {
        i: float(np.linalg.norm(np.subtract(a["position_m"], a["goal_m"]))) for i, a in state.items() if a["goal_m"]
    }


def wait_for(
    http: httpx.Client, condition: Callable[[dict[int, dict[str, Any]]], bool], timeout_s: float, what: str
) -> dict[int, dict[str, Any]]:
    """Poll GET /api/agents until `condition` holds; fail with the last states after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while True:
        state = agents(http)
        if condition(state):
            return state
        if time.monotonic() > deadline:
            summary = {
                i: (a["state"], [round(v, 2) for v in a["position_m"]], a.get("plan_status"), a.get("status_reason"))
                for i, a in state.items()
            }
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}: {summary}")
        time.sleep(0.05)
