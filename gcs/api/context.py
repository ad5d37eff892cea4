"""`Context`: what the operator interfaces (REST, UI) see of a running server.

The REST routes and the viser UI are written against this protocol, never against the
builder (`gcs.app.assembly`): the composition hands them its `gcs.app.context.ServerContext`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from gcs.observers.twins import TwinSet
from gcs.station.commands import CommandDispatcher
from gcs.station.station import Station


class Context(Protocol):
    """The running server as the operator interfaces use it."""

    @property
    def station(self) -> Station:
        """The station: agents, their states, planner and controller."""
        ...

    @property
    def dispatcher(self) -> CommandDispatcher:
        """The one command path (token check, e-stop fast lane)."""
        ...

    @property
    def twins(self) -> TwinSet | None:
        """Shadow twins of the physical agents, when configured."""
        ...

    @property
    def token(self) -> str:
        """Bearer token required for control actions."""
        ...

    @property
    def clock(self) -> Callable[[], float]:
        """Monotonic clock [s]."""
        ...

    def planners(self) -> list[str]:
        """Names of the planners an operator can select."""
        ...

    def controllers(self) -> list[str]:
        """Names of the controllers an operator can select."""
        ...

    def health(self) -> dict[str, Any]:
        """Loop rates, overruns, lateness, CPU and counters (`GET /api/health`)."""
        ...
