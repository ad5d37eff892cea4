"""Geometric formation flights (PD-shapes, DESIGN §4): closed triangle, circle, rhombus and ellipse paths.

Each agent flies from its home (its position at the first update) to the westmost point of
one shape, around the closed shape counter-clockwise and back home. Corners (polygon
vertices, and where the transit meets the loop) are smoothed with the spatial arcs of
`gcs.planning.paths`, and the whole route is flown rest-to-rest at `speed_m_s`.

Randomised, collision-free assignment: with the injected seed the planner draws a
permutation of shapes to agents and a launch order (agent k of the order starts
k * launch_interval_s later), samples all routes on a common clock and keeps the first
draw whose agents never come closer than `safety_distance_m` (centre to centre); after
`max_draws` failures it reports NO_PATH for everyone and holds. Goals in the inputs are
ignored: the shapes are the mission. Agents report TRACKING while flying, REACHED at home.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from gcs.planning.base import Planner, PlanningInput, PlanStatus, PlanUpdate
from gcs.planning.config import ConfigPart, NonNegativeFloat, PlannerConfig, PositiveFloat
from gcs.planning.paths import TABLE_DT_S, PathBank, smooth_corners, time_path
from gcs.types import TrajectorySample
from gcs.virtual_world.world import World

LOOP_POINTS = 72
"""Points on a circle or ellipse loop [-]."""
CHECK_DT_S = 0.1
"""Time step of the pairwise separation check of a draw [s]."""


class ShapeSpec(ConfigPart):
    """One closed shape: kind, centre [m; ENU] and half sizes (a along x, b along y) [m].

    triangle: equilateral with circumradius a; circle: radius a; rhombus: half diagonals a, b;
    ellipse: semi-axes a, b.
    """

    kind: Literal["triangle", "circle", "rhombus", "ellipse"]
    center_m: tuple[float, float, float]
    a_m: PositiveFloat
    b_m: PositiveFloat | None = None


def _default_shapes() -> list[ShapeSpec]:
    kinds = ("triangle", "circle", "rhombus", "ellipse", "circle")
    return [
        ShapeSpec(kind=k, center_m=(3.0, y, 1.0), a_m=1.1 if k != "ellipse" else 1.3, b_m=0.9)  # type: ignore[arg-type]
        for k, y in zip(kinds, (-6.0, -3.0, 0.0, 3.0, 6.0), strict=True)
    ]


class ShapesConfig(PlannerConfig):
    """Parameters of the `shapes` planner (configs/planners/shapes.yaml)."""

    planner: Literal["shapes"] = "shapes"
    shapes: list[ShapeSpec] = Field(default_factory=_default_shapes)
    speed_m_s: PositiveFloat = 1.6
    acceleration_m_s2: PositiveFloat = 2.5
    """Tangential and centripetal (v^2 / R) acceleration limit [m/s^2]."""
    launch_interval_s: NonNegativeFloat = 0.8
    corner_fraction: PositiveFloat = 0.3
    """f of the spatial-arc smoothing (DESIGN §4, APF-3D) [-]."""
    safety_distance_m: PositiveFloat = 0.5
    """Smallest planned centre-to-centre distance between agents [m]."""
    max_draws: int = Field(default=200, gt=0)


def shape_loop(shape: ShapeSpec) -> np.ndarray:
    """Closed loop (L, 3) [m], counter-clockwise, from and back to its westmost point."""
    a = shape.a_m
    b = shape.b_m if shape.b_m is not None else a
    centre = np.array(shape.center_m)
    if shape.kind in ("circle", "ellipse"):
        radius_y = a if shape.kind == "circle" else b
        theta = np.pi + np.linspace(0.0, 2.0 * np.pi, LOOP_POINTS + 1)
        xy = np.column_stack([a * np.cos(theta), radius_y * np.sin(theta)])
    elif shape.kind == "triangle":
        angles = np.pi + np.array([0.0, 2.0, 4.0, 6.0]) * np.pi / 3.0
        xy = a * np.column_stack([np.cos(angles), np.sin(angles)])
    else:
        xy = np.array([[-a, 0.0], [0.0, -b], [a, 0.0], [0.0, b], [-a, 0.0]])
    return centre + np.column_stack([xy, np.zeros(len(xy))])


class ShapesPlanner(Planner):
    """Formation shapes with a seeded, collision-checked random assignment and launch order."""

    name = "shapes"

    def __init__(self, world: World, config: ShapesConfig, *, count: int, seed: int = 0) -> None:
        if len(config.shapes) < count:
            raise ValueError(f"shapes planner has {len(config.shapes)} shapes for {count} agents; add shapes")
        self.world, self.config, self.count = world, config, count
        self._rng = np.random.default_rng(seed)
        self._bank: PathBank | None = None
        self._status = np.full(count, PlanStatus.IDLE, dtype=np.int64)
        self._messages = [""] * count
        self.assignment = np.full(count, -1)
        """Shape index of each agent (after the first update)."""
        self.launch_time_s: np.ndarray = np.zeros(count)
        self.min_planned_distance_m = np.inf
        self._time_s = 0.0

    def _tables(self, homes: np.ndarray, assignment: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        c = self.config
        tables: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        for agent, shape_index in enumerate(assignment.tolist()):
            loop = shape_loop(c.shapes[shape_index])
            route = np.vstack([homes[agent], loop, homes[agent]])
            smooth = smooth_corners(route, c.corner_fraction)
            position, velocity, acceleration, _ = time_path(smooth, c.speed_m_s, c.acceleration_m_s2)
            tables.append((position, velocity, acceleration))
        return tables

    def _draw(self, homes: np.ndarray, start_time_s: float) -> bool:
        c = self.config
        for _ in range(c.max_draws):
            assignment = self._rng.permutation(len(c.shapes))[: self.count]
            launch = start_time_s + self._rng.permutation(self.count) * c.launch_interval_s
            tables = self._tables(homes, assignment)
            bank = PathBank(homes)
            for agent, table in enumerate(tables):
                bank.set(agent, (table[0], table[1], table[2]), float(launch[agent]))
            times = np.arange(start_time_s, float(np.max(bank.end_time_s())) + CHECK_DT_S, CHECK_DT_S)
            positions = bank.positions(times)
            gap = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
            gap[:, np.arange(self.count), np.arange(self.count)] = np.inf
            closest = float(np.min(gap)) if self.count > 1 else np.inf
            if closest >= c.safety_distance_m:
                self._bank, self.assignment, self.launch_time_s = bank, assignment, launch
                self.min_planned_distance_m = closest
                return True
        return False

    def update(self, inputs: PlanningInput) -> PlanUpdate:
        """First call: draw the assignment and fly; later calls report progress (TRACKING -> REACHED)."""
        inputs.check_count(self.count)
        t = float(inputs.time_s)
        self._time_s = t
        replanned = np.zeros(self.count, dtype=bool)
        if self._bank is None:
            homes = np.asarray(inputs.position, dtype=float).copy()
            if self._draw(homes, t):
                self._status[:] = PlanStatus.TRACKING
                replanned[:] = True
            else:
                self._bank = PathBank(homes)
                self._status[:] = PlanStatus.NO_PATH
                self._messages = [f"no collision-free assignment in {self.config.max_draws} draws"] * self.count
        assert self._bank is not None  # set by _draw or just above
        if replanned.any() or self._status[0] == PlanStatus.NO_PATH:
            self._bank.yaw = np.asarray(inputs.yaw, dtype=float).copy()
        flying = self._status == PlanStatus.TRACKING
        done = flying & (t >= self._bank.end_time_s() - TABLE_DT_S)
        self._status[done] = PlanStatus.REACHED
        return PlanUpdate(status=self._status.copy(), messages=tuple(self._messages), replanned=replanned)

    def sample(self, time_s: float) -> TrajectorySample:
        if self._bank is None:
            raise RuntimeError("call update() before sample(): the planner has not seen the agents yet")
        return self._bank.sample(time_s)

    def preview(self, agent: int, horizon_s: float = 5.0, points: int = 50) -> np.ndarray:
        if self._bank is None:
            return np.zeros((0, 3))
        return self._bank.positions(np.linspace(self._time_s, self._time_s + horizon_s, points))[:, agent]
