"""The pipeline planner next to holding agents: keep-outs the whole trajectory respects, goals occupied by a
holding agent (an explicit NO_PATH, then the slot once it is free), and trajectories that end short of the goal.

The agents track their references perfectly (the position is the reference at each 10 Hz update); holding
agents are not controlled by the planner, as in the server once an agent has reached its goal and hovers.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.planning import PlanningInput, PlanStatus, make_planner
from gcs.planning.trajectory import Polynomial
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world

pytestmark = pytest.mark.unit

RADIUS_M = 0.1
UPDATE_S = 0.1
"""Planner update period [s] (the server's 10 Hz)."""


def _room() -> World:
    return World(bounds=AxisAlignedBox(np.array([-6.0, -4.0, 0.0]), np.array([6.0, 4.0, 3.0])))


def _inputs(t: float, position: np.ndarray, goal: np.ndarray, active: np.ndarray, velocity=None) -> PlanningInput:
    n = position.shape[0]
    return PlanningInput(
        time_s=t,
        position=position.copy(),
        velocity=np.zeros((n, 3)) if velocity is None else velocity.copy(),
        yaw=np.zeros(n),
        goal=np.where(active[:, None], goal, np.nan),
        active=active.copy(),
        radius=np.full(n, RADIUS_M),
    )


class _Flight:
    """Perfect tracking: controlled agents sit on their reference; holding ones stay where they are put."""

    def __init__(self, planner, start: np.ndarray, goal: np.ndarray, active: np.ndarray) -> None:
        self.planner, self.goal, self.active = planner, goal.astype(float), active.copy()
        self.position, self.velocity = start.astype(float).copy(), np.zeros_like(start, dtype=float)
        self.t = 0.0
        self.update = planner.update(_inputs(self.t, self.position, self.goal, self.active))
        self.min_gap_m = np.inf
        self.messages: set[str] = set(self.update.messages)

    def run(self, seconds: float, until_reached: bool = False):
        for _ in range(round(seconds / UPDATE_S)):
            self.t += UPDATE_S
            reference = self.planner.sample(self.t)
            self.position[self.active] = reference.position[self.active]
            self.velocity[self.active] = reference.velocity[self.active]
            self.velocity[~self.active] = 0.0
            gap = np.linalg.norm(self.position[:, None] - self.position[None], axis=-1)
            self.min_gap_m = min(self.min_gap_m, float(np.min(gap[~np.eye(len(gap), dtype=bool)])))
            self.update = self.planner.update(_inputs(self.t, self.position, self.goal, self.active, self.velocity))
            self.messages |= set(self.update.messages)
            reached = self.update.status == PlanStatus.REACHED
            # As the station does: an agent that reached its goal hovers there, no longer on a mission.
            self.active &= ~reached
            if until_reached and not self.active.any():
                return self.update
        return self.update


def _keep_out_m(planner) -> float:
    return 2 * RADIUS_M + planner.config.inter_agent_margin_m


def test_path_past_a_holding_agent_keeps_out_and_arrives():
    """Agent 1 hovers at its slot; agent 0's slot is 1 m beyond it on the same line. A* goes round the
    keep-out, and so must the shortcut corridor: before, the straight shortcut cut through agent 1, the
    conflict check refused it, every retry gave the same corridor, and agent 0 waited for ever."""
    planner = make_planner("pipeline", _room(), count=2)
    start = np.array([[-3.0, 0.0, 1.5], [0.0, 0.0, 1.5]])
    goal = np.array([[1.0, 0.0, 1.5], [np.nan] * 3])
    flight = _Flight(planner, start, goal, np.array([True, False]))
    update = flight.run(20.0, until_reached=True)
    assert update.status[0] == PlanStatus.REACHED, (update.status, update.messages)
    np.testing.assert_allclose(flight.position[0], goal[0], atol=planner.config.goal_tolerance_m)
    assert not any("waiting" in m or "blocked" in m for m in flight.messages), flight.messages
    assert flight.min_gap_m >= _keep_out_m(planner) - 1e-6, flight.min_gap_m


def test_goal_occupied_by_a_holding_agent_is_no_path_until_it_leaves():
    planner = make_planner("pipeline", _room(), count=2)
    start = np.array([[-2.0, 0.0, 1.5], [2.0, 0.0, 1.5]])
    goal = np.array([[2.0, 0.0, 1.5], [np.nan] * 3])
    flight = _Flight(planner, start, goal, np.array([True, False]))
    assert flight.update.status[0] == PlanStatus.NO_PATH
    assert flight.update.messages[0] == "goal slot occupied by agent(s) 1"
    update = flight.run(3.0)  # it retries, and holds where it is meanwhile
    assert update.status[0] == PlanStatus.NO_PATH and update.messages[0] == "goal slot occupied by agent(s) 1"
    np.testing.assert_allclose(flight.position[0], start[0], atol=1e-9)
    flight.position[1] = [2.0, 2.5, 1.5]  # agent 1 moves on (as an operator would fly it away)
    update = flight.run(15.0, until_reached=True)
    assert update.status[0] == PlanStatus.REACHED, (update.status, update.messages)
    np.testing.assert_allclose(flight.position[0], goal[0], atol=planner.config.goal_tolerance_m)


def test_swarm_goal_in_the_forest_every_agent_reaches_its_slot():
    """The server's swarm goal of the integration test, planner only: 6 agents from the forest's start grid
    to a 1 m formation at (-4, 1, 1.2), with weighted A*. Before, agents waited for ever for the agents already
    hovering on the slots next to theirs (and two lower ones for each other)."""
    forest = load_world("forest")
    planner = make_planner("pipeline", forest, {"heuristic_weight": 1.2}, count=6)
    start = np.array([[-9.5, y, 1.0] for y in (-1.5, -0.5, 0.5, 1.5)] + [[-8.5, -0.5, 1.0], [-8.5, 0.5, 1.0]])
    goal = np.array(
        [[-3.0, 0.5, 1.2], [-5.0, 0.5, 1.2], [-4.0, 1.5, 1.2], [-5.0, 1.5, 1.2], [-4.0, 0.5, 1.2], [-3.0, 1.5, 1.2]]
    )  # the station's nearest-slot assignment for these starts
    flight = _Flight(planner, start, goal, np.ones(6, dtype=bool))
    update = flight.run(40.0, until_reached=True)
    assert not flight.active.any(), (update.status, update.messages)
    assert np.all(np.linalg.norm(flight.position - goal, axis=1) <= planner.config.goal_tolerance_m)
    assert flight.min_gap_m >= _keep_out_m(planner) - 0.05, flight.min_gap_m


def test_trajectory_ending_short_of_the_goal_is_replanned():
    planner = make_planner("pipeline", _room(), count=1)
    start, goal = np.array([[-3.0, 0.0, 1.5]]), np.array([[3.0, 0.0, 1.5]])
    planner.update(_inputs(0.0, start, goal, np.array([True])))
    short = np.array([0.0, 0.0, 1.5])
    planner._bank.set(0, Polynomial.hold(short, -1.0))  # a plan that ended 3 m short, still "tracking"
    update = planner.update(_inputs(0.1, short[None], goal, np.array([True])))
    assert update.replanned[0] and update.status[0] == PlanStatus.TRACKING
    np.testing.assert_allclose(planner.trajectory(0).sample(np.array([1e6]))[0][0], goal[0], atol=1e-6)


def test_blocked_cells_cover_every_point_within_the_radius():
    """A point closer than the radius to a centre always lies in a blocked cell (exact per cell box)."""
    planner = make_planner("pipeline", _room(), count=1)
    planner.update(_inputs(0.0, np.array([[0.0, 0.0, 1.5]]), np.array([[1.0, 0.0, 1.5]]), np.array([True])))
    search = planner._search
    rng = np.random.default_rng(7)
    radius = 0.5
    centres = rng.uniform([-2, -2, 1], [2, 2, 2], size=(5, 3))
    blocked = set(search.blocked_cells(centres, radius).tolist())
    points = rng.uniform([-3, -3, 0.3], [3, 3, 2.7], size=(20000, 3))
    near = np.min(np.linalg.norm(points[:, None] - centres[None], axis=-1), axis=1) < radius
    cells = search.grid.index_of(points[near])
    assert all(search.flat_of(cell) in blocked for cell in cells)
    assert near.sum() > 100
    # and not much more: every blocked cell's box comes within the radius of some centre
    boxes = search.grid.centre_of(search.cells_of(np.array(sorted(blocked))))
    gap = np.maximum(np.abs(boxes[:, None] - centres[None]) - 0.5 * search.grid.resolution_m, 0.0)
    assert np.all(np.min(np.linalg.norm(gap, axis=-1), axis=1) < radius)
