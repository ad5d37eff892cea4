"""A `Campaign`: identification manoeuvres flown in sequence by N agents, with transfers and hover gaps.

Each step flies one manoeuvre on selected agents (indices into the campaign's N); the others
hold where they are. Before a step the selected agents move rest-to-rest from where they are to
the manoeuvre's start points (straight lines, so a convex geofence box that contains both ends
contains the transfer), then hover for `gap_s`; after it they hover `gap_s` again. The whole
campaign is one reference function of time, `sample(t)` -> (N, ...) arrays, ready for
`gcs.headless.fly`, and `segments` tells which time window flew which manoeuvre (to split the
flight logs into fit and held-out sets for the gap tool).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.references.base import Reference, constant_sample
from gcs.identification.excitation import RestToRest
from gcs.identification.manoeuvres import Manoeuvre
from gcs.types import TrajectorySample
from gcs.virtual_world.geofence import AxisAlignedBox

DEFAULT_GAP_S = 2.0
"""Hover before and after each manoeuvre [s]: the previous transient settles."""
TRANSFER_SPEED_M_S = 0.5
"""Average speed of the rest-to-rest transfers between manoeuvres [m/s]."""
MIN_TRANSFER_S = 2.0


@dataclass(frozen=True, eq=False)
class Shifted(Reference):
    """`base` moved by `offset` [m; ENU] (3,)."""

    base: Reference
    offset: np.ndarray

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        s = self.base.sample(t)
        return dataclasses.replace(s, position=s.position + self.offset)


@dataclass(frozen=True)
class Segment:
    """Time window [start_s, end_s) of one campaign step; `manoeuvre_start_s` is when its manoeuvre begins."""

    name: str
    kind: str
    agents: tuple[int, ...]
    start_s: float
    manoeuvre_start_s: float
    manoeuvre_end_s: float
    end_s: float


@dataclass(frozen=True, eq=False)
class _Phase:
    start_s: float
    end_s: float
    references: tuple[Reference, ...]
    """One per agent, sampled with time since `start_s`."""


@dataclass(frozen=True, eq=False)
class Campaign:
    """Manoeuvres in sequence for `initial_positions` (N, 3) agents; build with `Campaign.build`."""

    initial_positions: np.ndarray
    segments: tuple[Segment, ...]
    _phases: tuple[_Phase, ...] = field(repr=False)

    @property
    def count(self) -> int:
        return int(self.initial_positions.shape[0])

    @property
    def duration_s(self) -> float:
        return self._phases[-1].end_s if self._phases else 0.0

    @staticmethod
    def build(
        initial_positions: ArrayLike,
        steps: Sequence[tuple[Manoeuvre, Sequence[int]]],
        geofence: AxisAlignedBox,
        *,
        gap_s: float = DEFAULT_GAP_S,
    ) -> Campaign:
        """Sequence `steps` (manoeuvre, agent indices); every manoeuvre is checked against `geofence`.

        Raises:
            ValueError: an agent index out of range, agents/manoeuvre count mismatch, a start
                point or manoeuvre outside the geofence.
        """
        current = np.array(initial_positions, dtype=float, copy=True)
        if current.ndim != 2 or current.shape[1] != 3:
            raise ValueError(f"initial_positions must be shaped (N, 3), got {current.shape}")
        n = current.shape[0]
        outside = ~geofence.contains(current)
        if np.any(outside):
            raise ValueError(f"agent {int(np.argmax(outside))} starts outside the geofence")
        phases: list[_Phase] = []
        segments: list[Segment] = []
        clock = 0.0
        for manoeuvre, agents in steps:
            agents = tuple(int(a) for a in agents)
            if len(agents) != manoeuvre.count:
                raise ValueError(f"manoeuvre {manoeuvre.name!r} flies {manoeuvre.count} agent(s), got {len(agents)}")
            if len(set(agents)) != len(agents) or any(not 0 <= a < n for a in agents):
                raise ValueError(f"manoeuvre {manoeuvre.name!r}: agents {agents} must be distinct indices below {n}")
            manoeuvre.check(geofence)
            start = manoeuvre.start_positions
            distance = float(np.max(np.linalg.norm(start - current[list(agents)], axis=1)))
            transfer_s = max(MIN_TRANSFER_S, distance / TRANSFER_SPEED_M_S)
            holds = tuple(_hold(p) for p in current)
            transfer = list(holds)
            for k, a in enumerate(agents):
                transfer[a] = RestToRest(points=np.stack([current[a], start[k]]), move_s=transfer_s, hold_s=0.0)
            begin = clock
            phases.append(_Phase(clock, clock + transfer_s + gap_s, tuple(transfer)))
            clock += transfer_s + gap_s
            current[list(agents)] = start
            flying = [*(_hold(p) for p in current)]
            for k, a in enumerate(agents):
                flying[a] = manoeuvre.references[k]
            phases.append(_Phase(clock, clock + manoeuvre.duration_s, tuple(flying)))
            manoeuvre_start = clock
            clock += manoeuvre.duration_s
            current[list(agents)] = manoeuvre.end_positions
            phases.append(_Phase(clock, clock + gap_s, tuple(_hold(p) for p in current)))
            segments.append(Segment(manoeuvre.name, manoeuvre.kind, agents, begin, manoeuvre_start, clock,
                                    clock + gap_s))
            clock += gap_s
        if not phases:
            raise ValueError("a campaign needs at least one manoeuvre")
        return Campaign(np.asarray(initial_positions, dtype=float), tuple(segments), tuple(phases))

    def sample(self, t: float | ArrayLike) -> TrajectorySample:
        """References of all N agents at time(s) t [s]: arrays t.shape + (N, 3), t.shape + (N,)."""
        times = np.asarray(t, dtype=float)
        if times.ndim == 0:
            phase = self._phase_at(float(times))
            local = np.asarray(min(max(float(times), phase.start_s), phase.end_s) - phase.start_s)
            samples = [r.sample(local) for r in phase.references]
            return TrajectorySample.stack(samples, axis=0)
        flat = times.reshape(-1)
        out = [self.sample(float(x)) for x in flat]
        return TrajectorySample.stack(out, axis=0).map(lambda v: v.reshape(*times.shape, *v.shape[1:]))

    def __call__(self, t: float) -> TrajectorySample:
        """`sample(t)` for one time: the `gcs.headless.ReferenceFunction` form."""
        return self.sample(t)

    def _phase_at(self, t: float) -> _Phase:
        starts = [p.start_s for p in self._phases]
        index = int(np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self._phases) - 1))
        return self._phases[index]

    def segment(self, name: str) -> Segment:
        for segment in self.segments:
            if segment.name == name:
                return segment
        raise ValueError(f"no manoeuvre {name!r} in the campaign; it has {', '.join(s.name for s in self.segments)}")


def _hold(point: np.ndarray) -> Reference:
    return _Hold(np.asarray(point, dtype=float).copy())


@dataclass(frozen=True, eq=False)
class _Hold(Reference):
    point: np.ndarray

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        return constant_sample(self.point, 0.0, t)
