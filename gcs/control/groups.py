"""One controller made of several: each block of agents is flown by its own controller (or gains).

Physical agents flown with attitude setpoints over MAVLink close their loop through the
radio link, the mocap system and the autopilot (measured about 65 ms in the emulated rig,
docs/architecture.md), where virtual agents close it in the simulator with none: they
need gains with more delay margin. `ControllerGroups` keeps the station's one-controller
interface (STYLE 3) while each contiguous block of the fleet (a backend's agents) gets
its own controller, integrators included.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.control.base import Controller, ControllerConfig, broadcast_reference
from gcs.types import AttitudeTarget, QuadState, TrajectorySample


class ControllerGroups(Controller):
    """Controllers for contiguous blocks of agents, seen as one.

    Args:
        groups: (rows, controller) pairs; the slices must tile 0..N in order, each controller
            built for the vehicles of its rows.
    """

    def __init__(self, groups: Sequence[tuple[slice, Controller]]) -> None:
        if not groups:
            raise ValueError("ControllerGroups needs at least one group")
        start = 0
        for rows, _ in groups:
            if rows.start != start or rows.stop is None or rows.stop <= start or rows.step not in (None, 1):
                raise ValueError(f"controller groups must tile the agents in order; got {[g for g, _ in groups]}")
            start = rows.stop
        first = groups[0][1]
        super().__init__(first.params, first.config)
        self.groups = tuple(groups)
        self.name = first.name  # type: ignore[misc]
        self.count = start

    @property
    def configs(self) -> list[ControllerConfig]:
        """The config of each group, in order."""
        return [controller.config for _, controller in self.groups]

    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget:
        if state.count != self.count:
            raise ValueError(f"controller groups are for {self.count} agents, the state has {state.count}")
        reference = broadcast_reference(reference, self.count)
        parts = [c.compute(state.rows(rows), reference.rows(rows), dt) for rows, c in self.groups]
        torques = [p.torque for p in parts]
        if any(t is None for t in torques) and not all(t is None for t in torques):
            raise ValueError("controller groups must all command body torques or none (one kind of controller)")
        return AttitudeTarget.concatenate(parts)

    def reset(self, mask: np.ndarray | None = None) -> None:
        for rows, controller in self.groups:
            controller.reset(None if mask is None else np.asarray(mask, dtype=bool)[rows])
