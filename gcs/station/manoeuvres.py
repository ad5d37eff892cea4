"""Identification manoeuvres flown by the station: build from a name + params, check, fly as references.

An operator (REST or UI) asks for a manoeuvre of `gcs.identification.manoeuvres` by name with
keyword parameters; `build_manoeuvre` makes one copy per selected agent from its hover point
(the stacked pair takes two agents: the lower first) and refuses, with the reason, unknown names
or parameters, bad values, and a path that leaves the geofence or passes closer to an obstacle
than the agent's collision radius. `ManoeuvreRunner` keeps the running manoeuvres: each control
tick it overwrites the references of their agents (in the mission state) with the manoeuvre's
sample and reports the agents whose manoeuvre ended (the station then makes them hover). An
agent that leaves the mission state (e-stop, land, link lost) or gets a goal drops its manoeuvre.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.control.references.base import Reference
from gcs.identification import manoeuvres as library
from gcs.identification.manoeuvres import GEOFENCE_CHECK_RATE_HZ, Manoeuvre
from gcs.types import TrajectorySample
from gcs.virtual_world.world import World

MAX_MANOEUVRE_S = 600.0
"""Longest manoeuvre the server flies [s]."""
STACKED_PAIR = "stacked"

FACTORIES: dict[str, Callable[..., Manoeuvre]] = {
    "hover": library.hover_hold,
    "steps": library.position_steps,
    "thrust_chirp": library.thrust_chirp,
    "attitude_chirp": library.attitude_chirp,
    "circle": library.circle,
    "ground": library.ground_passes,
    STACKED_PAIR: library.stacked_pair,
}
"""Manoeuvre name -> factory(hover, geofence, **params) of gcs.identification.manoeuvres."""
_SEQUENCE_PARAMS = {"heights_m"}


@dataclass(frozen=True, slots=True)
class ManoeuvreRequest:
    """A manoeuvre by name with keyword parameters (units in the names: speed_m_s, radius_m, ...)."""

    name: str
    params: Mapping[str, Any]


def manoeuvre_parameters(name: str) -> dict[str, Any]:
    """The keyword parameters of manoeuvre `name` and their defaults (ValueError for an unknown name)."""
    factory = _factory(name)
    return {
        p.name: (None if p.default is inspect.Parameter.empty else p.default)
        for p in inspect.signature(factory).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }


def _factory(name: str) -> Callable[..., Manoeuvre]:
    try:
        return FACTORIES[name]
    except KeyError:
        raise ValueError(f"unknown manoeuvre {name!r}; known: {', '.join(FACTORIES)}") from None


def _coerce(name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    allowed = manoeuvre_parameters(name)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(f"manoeuvre {name!r} has no parameter(s) {', '.join(unknown)}; it takes: {', '.join(allowed)}")
    values: dict[str, Any] = {}
    for key, value in params.items():
        default = allowed[key]
        if key in _SEQUENCE_PARAMS:
            values[key] = tuple(float(v) for v in np.atleast_1d(np.asarray(value, dtype=float)))
        elif isinstance(default, int) and not isinstance(default, bool):
            if float(value) != int(value):
                raise ValueError(f"manoeuvre {name!r}: {key} must be a whole number, got {value}")
            values[key] = int(value)
        else:
            values[key] = float(value)
        if not np.all(np.isfinite(np.asarray(values[key], dtype=float))):
            raise ValueError(f"manoeuvre {name!r}: {key} must be finite, got {value}")
    return values


def build_manoeuvre(
    request: ManoeuvreRequest, hover_m: np.ndarray, world: World, radius_m: np.ndarray
) -> Manoeuvre:
    """One manoeuvre for K agents hovering at `hover_m` (K, 3) [m], checked against the world.

    Args:
        request: name and keyword parameters.
        hover_m: the agents' hover points [m; ENU], (K, 3).
        world: geofence and obstacles.
        radius_m: the agents' collision radii [m], (K,).

    Raises:
        ValueError: with the reason (unknown name or parameter, bad value, geofence, obstacle, duration).
    """
    factory = _factory(request.name)
    params = _coerce(request.name, request.params)
    hover_m = np.atleast_2d(np.asarray(hover_m, dtype=float))
    box = world.geofence.bounding_box
    pair = request.name == STACKED_PAIR
    if pair and hover_m.shape[0] != 2:
        raise ValueError(f"the stacked pair flies two agents (lower first), got {hover_m.shape[0]}")
    try:
        if pair:
            manoeuvre = factory(hover_m[0], box, **params)
            if np.linalg.norm(manoeuvre.start_positions[1] - hover_m[1]) > 0.0:
                manoeuvre = _with_transfer(manoeuvre, hover_m, box)
        else:
            copies = [factory(point, box, **params) for point in hover_m]
            manoeuvre = Manoeuvre(copies[0].name, tuple(c.references[0] for c in copies), copies[0].duration_s,
                                  copies[0].kind)
    except (TypeError, ZeroDivisionError) as error:
        raise ValueError(f"manoeuvre {request.name!r}: {error}") from None
    if not 0.0 < manoeuvre.duration_s <= MAX_MANOEUVRE_S:
        raise ValueError(
            f"manoeuvre {request.name!r} lasts {manoeuvre.duration_s:.0f} s; at most {MAX_MANOEUVRE_S:.0f} s"
        )
    _check_world(manoeuvre, world, np.asarray(radius_m, dtype=float))
    return manoeuvre


def _with_transfer(manoeuvre: Manoeuvre, hover_m: np.ndarray, box: Any) -> Manoeuvre:
    """The pair with the campaign's rest-to-rest transfer of the upper agent to its start point first."""
    from gcs.identification.campaign import Campaign

    campaign = Campaign.build(hover_m, [(manoeuvre, (0, 1))], box)
    return Manoeuvre(manoeuvre.name, tuple(_CampaignRow(campaign, k) for k in range(2)), campaign.duration_s,
                     manoeuvre.kind)


@dataclass(frozen=True, eq=False)
class _CampaignRow(Reference):
    """Row k of a campaign as a reference of one agent."""

    campaign: Any
    row: int

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        s = self.campaign.sample(t)
        axis = np.asarray(t).ndim
        return TrajectorySample(*(np.take(getattr(s, f), self.row, axis=axis)
                                  for f in ("position", "velocity", "acceleration", "yaw", "yaw_rate", "jerk")))


def _check_world(manoeuvre: Manoeuvre, world: World, radius_m: np.ndarray) -> None:
    times = np.linspace(0.0, manoeuvre.duration_s, max(2, math.ceil(manoeuvre.duration_s * GEOFENCE_CHECK_RATE_HZ)))
    positions = manoeuvre.sample(times).position  # (T, K, 3)
    points = positions.reshape(-1, 3)
    outside = ~world.geofence.contains(points)
    if outside.any():
        t, k = divmod(int(np.argmax(outside)), manoeuvre.count)
        raise ValueError(f"manoeuvre {manoeuvre.name!r}: agent {k} leaves the geofence at t = {times[t]:.2f} s, "
                         f"position ({', '.join(f'{v:.2f}' for v in positions[t, k])}) m")
    if world.obstacle_count:
        clearance = world.distance(points).reshape(times.size, manoeuvre.count) - radius_m[None, :]
        if (clearance < 0.0).any():
            t, k = divmod(int(np.argmin(clearance)), manoeuvre.count)
            raise ValueError(f"manoeuvre {manoeuvre.name!r}: agent {k} passes within its collision radius of an "
                             f"obstacle at t = {times[t]:.2f} s, position "
                             f"({', '.join(f'{v:.2f}' for v in positions[t, k])}) m")


@dataclass(frozen=True, slots=True)
class ManoeuvreRun:
    """A manoeuvre flown by fleet `rows` since station time `start_s`."""

    manoeuvre: Manoeuvre
    rows: np.ndarray
    start_s: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.manoeuvre.duration_s


class ManoeuvreRunner:
    """The running manoeuvres of a fleet of `count` agents."""

    def __init__(self, count: int) -> None:
        self.count = count
        self.runs: list[ManoeuvreRun] = []

    @property
    def active(self) -> np.ndarray:
        """(N,) bool: agents flying a manoeuvre."""
        mask = np.zeros(self.count, dtype=bool)
        for run in self.runs:
            mask[run.rows] = True
        return mask

    def start(self, rows: np.ndarray, manoeuvre: Manoeuvre, time_s: float) -> None:
        rows = np.asarray(rows, dtype=int)
        self.cancel(np.isin(np.arange(self.count), rows))
        self.runs.append(ManoeuvreRun(manoeuvre, rows, time_s))

    def cancel(self, mask: np.ndarray) -> np.ndarray:
        """Drop the manoeuvres of the agents in `mask` (a pair stops together); (N,) bool of every dropped agent."""
        dropped = np.zeros(self.count, dtype=bool)
        kept = []
        for run in self.runs:
            if mask[run.rows].any():
                dropped[run.rows] = True
            else:
                kept.append(run)
        self.runs = kept
        return dropped

    def apply(
        self, time_s: float, reference: TrajectorySample, flying: np.ndarray
    ) -> tuple[TrajectorySample, np.ndarray]:
        """References with the manoeuvres' samples in their agents' rows, and the (N,) mask of those to hover now.

        Args:
            time_s: station time [s].
            reference: this tick's references (N rows); modified copies are returned.
            flying: (N,) bool, agents still in the mission state (the others drop their manoeuvre).

        Returns:
            The references, and the agents whose manoeuvre ended or whose pair partner left the mission.
        """
        done = self.cancel(~flying) & flying
        if not self.runs:
            return reference, done
        fields = {f: getattr(reference, f).copy() for f in ("position", "velocity", "acceleration", "yaw", "yaw_rate",
                                                             "jerk")}
        remaining = []
        for run in self.runs:
            local = min(max(time_s - run.start_s, 0.0), run.manoeuvre.duration_s)
            sample = run.manoeuvre.sample(local)
            for name, values in fields.items():
                values[run.rows] = getattr(sample, name)
            if time_s >= run.end_s:
                done[run.rows] = True
            else:
                remaining.append(run)
        self.runs = remaining
        return TrajectorySample(**fields), done
