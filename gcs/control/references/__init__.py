"""Reference trajectories for the controllers: `make_reference(name, **params)`.

Every reference samples a scalar time or an array of times into a `TrajectorySample`
(position, velocity, acceleration, jerk [m, s; ENU], yaw [rad] and yaw rate [rad/s]);
`reference.for_agents(position_offsets, time_offsets_s)` shares one among N agents.
"""

from __future__ import annotations

from typing import Any

from gcs.control.references.base import AgentReference, Reference
from gcs.control.references.curves import (
    DEFAULT_RAMP_TIME_S,
    Circle,
    Helix,
    Hover,
    Lemniscate,
    PhaseCurve,
    Step,
    smoothstep_phase,
)
from gcs.control.references.polynomial import MinimumJerk, minimum_jerk_coefficients

_REFERENCES: dict[str, type[Reference]] = {
    "hover": Hover,
    "step": Step,
    "circle": Circle,
    "helix": Helix,
    "lemniscate": Lemniscate,
    "minimum_jerk": MinimumJerk,
}


def available_references() -> list[str]:
    """Names accepted by `make_reference`."""
    return sorted(_REFERENCES)


def make_reference(name: str, **params: Any) -> Reference:
    """The reference `name` built from keyword parameters (those of its class).

    Raises:
        ValueError: unknown name, unknown parameter or a bad value, with the reason.
    """
    if name not in _REFERENCES:
        raise ValueError(f"unknown reference {name!r}; available: {', '.join(available_references())}")
    reference_type = _REFERENCES[name]
    try:
        return reference_type(**params)
    except TypeError as error:
        raise ValueError(f"reference {name!r}: {error}") from None


__all__ = [
    "DEFAULT_RAMP_TIME_S",
    "AgentReference",
    "Circle",
    "Helix",
    "Hover",
    "Lemniscate",
    "MinimumJerk",
    "PhaseCurve",
    "Reference",
    "Step",
    "available_references",
    "make_reference",
    "minimum_jerk_coefficients",
    "smoothstep_phase",
]
