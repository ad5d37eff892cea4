"""What the link tells its subscribers: `LinkEvent`, with an enum kind and typed fields.

Consumers read the fields (`mode`, `text`, `result`, ...); `LinkEvent.detail` renders the one
line of text shown to the operator and written to logs, so nobody parses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from gcs.mavlink_link.commands import CommandResult
from gcs.mavlink_link.protocol import Px4Mode


class LinkEventKind(StrEnum):
    """What happened (the values are the names used in logs and recordings)."""

    VEHICLE_DISCOVERED = "vehicle_discovered"
    """The first HEARTBEAT of a system id (`url`: the connection it came on)."""
    LINK_LOST = "link_lost"
    """No HEARTBEAT for `heartbeat_timeout_s`."""
    LINK_RECOVERED = "link_recovered"
    MODE_CHANGED = "mode_changed"
    """The vehicle's mode changed (`mode`, `custom_mode`)."""
    ARMED = "armed"
    DISARMED = "disarmed"
    OFFBOARD_LOST = "offboard_lost"
    """The vehicle left OFFBOARD on its own, a failsafe (`mode`: the new one; `text`: its last STATUSTEXT)."""
    STATUSTEXT = "statustext"
    """A STATUSTEXT line (`text`)."""
    OFFBOARD_RETRY = "offboard_retry"
    """An OFFBOARD request failed (`result`), request `request` of `requests`; another follows in `retry_in_s`."""
    OFFBOARD_FAILED = "offboard_failed"
    """The last OFFBOARD request of a sequence failed (`result`)."""
    OFFBOARD_ACCEPTED = "offboard_accepted"
    """OFFBOARD request `request` of `requests` was accepted."""


@dataclass(frozen=True, slots=True)
class LinkEvent:
    """Something the operator or the agent layer should know about vehicle `system_id` at `time_s` [s].

    Only the fields of its `kind` (see `LinkEventKind`) are set; the others keep their defaults.
    """

    kind: LinkEventKind
    system_id: int
    time_s: float
    mode: Px4Mode | None = None
    """mode_changed, offboard_lost: the vehicle's mode (None: a custom mode we do not know)."""
    custom_mode: int = 0
    """mode_changed, offboard_lost: the HEARTBEAT custom_mode."""
    text: str = ""
    """statustext: the line; offboard_lost: the vehicle's last STATUSTEXT ("" when it sent none)."""
    url: str = ""
    """vehicle_discovered: the connection the vehicle was heard on."""
    heartbeat_timeout_s: float = math.nan
    """link_lost: the silence that counts as lost [s]."""
    result: CommandResult | None = None
    """offboard_retry, offboard_failed, offboard_accepted: the OFFBOARD request's result."""
    request: int = 0
    """offboard_*: which OFFBOARD request of the sequence (1-based)."""
    requests: int = 0
    """offboard_*: how many requests the sequence makes at most."""
    retry_in_s: float = math.nan
    """offboard_retry: the pause before the next request [s]."""

    @property
    def mode_name(self) -> str:
        """The mode's name, or the custom_mode number of a mode we do not know."""
        return self.mode.name if self.mode is not None else str(self.custom_mode)

    @property
    def detail(self) -> str:
        """The event as one line of text for the operator and the logs."""
        kind = self.kind
        if kind == LinkEventKind.VEHICLE_DISCOVERED:
            return self.url
        if kind == LinkEventKind.LINK_LOST:
            return f"no heartbeat for {self.heartbeat_timeout_s:.1f} s"
        if kind == LinkEventKind.MODE_CHANGED:
            return self.mode_name
        if kind == LinkEventKind.OFFBOARD_LOST:
            return f"now {self.mode_name}; {self.text}"
        if kind == LinkEventKind.STATUSTEXT:
            return self.text
        if kind == LinkEventKind.OFFBOARD_ACCEPTED:
            return f"request {self.request}/{self.requests}"
        if kind in (LinkEventKind.OFFBOARD_RETRY, LinkEventKind.OFFBOARD_FAILED):
            result = self.result.result_name if self.result is not None else "?"
            text = f"OFFBOARD {result} (request {self.request}/{self.requests})"
            return f"{text}; again in {self.retry_in_s:.1f} s" if kind == LinkEventKind.OFFBOARD_RETRY else text
        return ""
