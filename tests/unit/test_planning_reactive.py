"""Reynolds leader-follower, APF-3D (merging, escape, arcs) and the path timing they share."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.planning import PlanStatus, make_planner
from gcs.planning.apf3d import Threats, merge_threats
from gcs.planning.paths import smooth_corners, time_path
from gcs.planning.reynolds import follower_commands
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.primitives import Cylinders
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import load_world
from tests.unit.planning_helpers import planning_inputs

pytestmark = pytest.mark.unit


def test_reynolds_law_matches_brute_force(rng):
    position = rng.uniform(-3, 3, (12, 3))
    delayed = position + rng.normal(0, 0.1, (12, 3))
    fast = follower_commands(position, delayed, 0, 2.5, 0.5, 0.15, 0.8)
    for i in range(1, 12):
        expected = np.zeros(3)
        for j in range(12):
            r = delayed[j] - position[i]
            if j != i and np.linalg.norm(r) < 2.5:
                expected += -0.5 * r / np.linalg.norm(r) ** 2 + 0.15 * r
        r_mig = delayed[0] - position[i]
        expected += 0.8 * r_mig / np.linalg.norm(r_mig)
        np.testing.assert_allclose(fast[i], expected, atol=1e-12)


def test_reynolds_followers_act_on_delayed_states():
    world = load_world("empty")
    planner = make_planner("reynolds", world, {"delay_s": 0.3, "k_sep": 0.0, "k_coh": 0.0}, count=2)
    goal = np.array([[8.0, 0.0, 1.0], [np.nan] * 3])
    leader_path = [np.array([[x, 0.0, 1.0], [-4.0, 2.0, 1.0]]) for x in (0.0, 0.0, 0.0, 0.0, 4.0)]
    for k, position in enumerate(leader_path):
        update = planner.update(planning_inputs(0.1 * k, position, goal))
    # At t = 0.4 the leader jumped to x = 4, but the follower still sees it at t = 0.1 (x = 0).
    velocity = planner.sample(0.4).velocity[1]
    expected = np.array([4.0, -2.0, 0.0]) / np.linalg.norm([4.0, -2.0])
    np.testing.assert_allclose(velocity, 0.8 * expected, atol=1e-9)
    assert update.status[0] == PlanStatus.TRACKING


def test_close_threats_merge_recursively():
    threats = Threats(np.array([[0, 0, 2], [0.5, 0, 2], [1.0, 0, 2], [5, 0, 2.0]]), np.full(4, 2.0),
                      np.full(4, 0.2), np.ones(4))  # fmt: skip
    merged, combined = merge_threats(threats, d_judge_m=0.8, amplification=1.5)
    assert merged.centre.shape[0] == 2 and combined.tolist() == [False, True]
    big = np.flatnonzero(combined)[0]
    assert merged.radius[big] >= 0.5 + 0.2 - 1e-9  # covers all three members
    assert merged.gain[big] > 3.0  # amplified: 1.5 * (1.5 * (1 + 1) + 1)


def test_apf_avoids_a_wall_of_pillars_or_refuses():
    bounds = AxisAlignedBox(np.array([-6.0, -6.0, 0.0]), np.array([6.0, 6.0, 4.0]))
    wall = Cylinders(np.array([[0.0, y] for y in np.arange(-1.2, 1.3, 0.4)]), np.full(7, 0.15), np.zeros(7),
                     np.full(7, 1.5))  # fmt: skip
    world = World(bounds=bounds, cylinders=wall)
    planner = make_planner("apf3d", world, count=1)
    start, goal = np.array([[-4.0, 0.0, 1.0]]), np.array([[4.0, 0.0, 1.0]])
    update = planner.update(planning_inputs(0.0, start, goal))
    assert planner.combined.any() and planner.threats.centre.shape[0] < 7  # close pillars combined
    if update.status[0] == PlanStatus.TRACKING:
        path = planner._bank.positions(np.arange(0.0, 30.0, 0.05))[:, 0]
        assert np.min(world.distance(path)) >= 0.1
        np.testing.assert_allclose(path[-1], goal[0], atol=0.05)
    else:
        assert update.status[0] == PlanStatus.NO_PATH and update.messages[0]
        np.testing.assert_allclose(planner.sample(3.0).position, start)


def test_spatial_arc_geometry():
    corner = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0]])
    arc = smooth_corners(corner, 0.5)[1:-1]
    # 90 degree corner, beta = 45 deg, l = 1: centre F = (1.5, 0.5), R = l sin cos = 0.5, tangents 0.5 from B.
    np.testing.assert_allclose(np.linalg.norm(arc[:, :2] - [1.5, 0.5], axis=1), 0.5, atol=1e-12)
    np.testing.assert_allclose(arc[0], [1.5, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(arc[-1], [2.0, 0.5, 0.0], atol=1e-12)
    position, velocity, acceleration, duration = time_path(smooth_corners(corner, 0.5), 1.0, 1.0)
    speed = np.linalg.norm(velocity, axis=1)
    assert np.max(speed) <= 1.0 + 1e-6 and duration > 4.0
    np.testing.assert_allclose(position[-1], corner[-1], atol=1e-9)
    assert np.max(np.linalg.norm(acceleration, axis=1)) < 2.5  # centripetal v^2/R bounded by the limit (+ FD noise)
