"""Swarm collision checker against a brute-force Python-loop reference on random scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.virtual_world.collision import DENSE_PAIR_LIMIT, check_swarm_collisions, track_collisions
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.primitives import Boxes, Cylinders, Spheres
from gcs.virtual_world.world import World

pytestmark = pytest.mark.unit


def random_world(rng):
    count = 12
    return World(
        bounds=AxisAlignedBox(np.zeros(3), np.array([20.0, 20.0, 4.0])),
        cylinders=Cylinders(
            rng.uniform(1.0, 19.0, (count, 2)), rng.uniform(0.2, 0.6, count), np.zeros(count), np.full(count, 3.0)
        ),
        boxes=Boxes(
            rng.uniform([2, 2, 0.5], [18, 18, 2.0], (3, 3)), rng.uniform(0.3, 1.0, (3, 3)), rng.uniform(0, 3, 3)
        ),
        spheres=Spheres(rng.uniform([2, 2, 1], [18, 18, 3], (3, 3)), rng.uniform(0.3, 0.8, 3)),
    )


def brute_force(world, positions, radii, ids, safety_distance_m, inflation_m):
    """One agent and one pair at a time, with the per-obstacle distances of the primitives."""
    n = len(positions)
    obstacle_events, clearance_obstacle = set(), []
    for a in range(n):
        p = positions[a : a + 1]
        distances = [kind.signed_distance(p)[0] for kind in (world.cylinders, world.boxes, world.spheres)]
        nearest = min(float(d.min()) for d in distances if d.size)
        clearance = nearest - radii[a] - inflation_m
        clearance_obstacle.append(clearance)
        if clearance < 0:
            obstacle_events.add((int(ids[a]), round(-clearance, 9)))
    agent_events, clearance_agent = set(), []
    for a in range(n):
        best = math.inf
        for b in range(n):
            if a == b:
                continue
            allowed = safety_distance_m if safety_distance_m is not None else radii[a] + radii[b]
            distance = math.dist(positions[a], positions[b])
            best = min(best, distance - allowed)
            if a < b and distance < allowed:
                agent_events.add((int(ids[a]), int(ids[b]), round(allowed - distance, 9)))
        clearance_agent.append(best)
    return obstacle_events, agent_events, np.array(clearance_obstacle), np.array(clearance_agent)


@pytest.mark.parametrize("count", [1, 7, DENSE_PAIR_LIMIT + 1, 300])
@pytest.mark.parametrize("mode", ["uniform radius", "mixed radii", "safety distance"])
def test_matches_brute_force(count, mode):
    rng = np.random.default_rng(count * 7 + len(mode))
    world = random_world(rng)
    positions = rng.uniform([0, 0, 0], [20, 20, 4], (count, 3))
    # Crowd some agents together so pairs collide at every size.
    positions[: count // 3] = positions[0] + rng.normal(scale=0.4, size=(count // 3, 3))
    if count > 1:
        positions[1] = positions[0] + [0.15, 0.0, 0.0]
    radii = np.full(count, 0.2) if mode == "uniform radius" else rng.uniform(0.05, 0.5, count)
    safety = 0.6 if mode == "safety distance" else None
    ids = rng.permutation(1000)[:count]
    inflation = 0.1

    report = check_swarm_collisions(
        world, positions, radii, agent_ids=ids, safety_distance_m=safety, obstacle_inflation_m=inflation, time_s=2.5
    )
    obstacle_ref, agent_ref, clearance_obstacle, clearance_agent = brute_force(
        world, positions, radii, ids, safety, inflation
    )

    got_obstacle = {(e.agent_id, round(e.penetration_m, 9)) for e in report.events if e.kind == "obstacle"}
    got_agent = {(e.agent_id, e.other_agent_id, round(e.penetration_m, 9)) for e in report.events if e.kind == "agent"}
    assert got_obstacle == obstacle_ref
    assert got_agent == agent_ref
    np.testing.assert_allclose(report.obstacle_clearance_m, clearance_obstacle, atol=1e-12)
    np.testing.assert_allclose(report.agent_clearance_m, clearance_agent, atol=1e-12)
    assert all(e.time_s == 2.5 and e.penetration_m > 0 for e in report.events)
    if count > 1:
        assert len(agent_ref) > 0
        partner = report.nearest_agent_index
        assert np.all(partner != np.arange(count))
        np.testing.assert_array_equal(report.in_collision, (clearance_obstacle < 0) | (clearance_agent < 0))


def test_event_details_for_a_known_scene():
    world = World(
        bounds=AxisAlignedBox(np.zeros(3), np.array([10.0, 10.0, 4.0])),
        cylinders=Cylinders(np.array([[5.0, 5.0]]), np.array([0.4]), np.zeros(1), np.array([4.0])),
    )
    # agent 10 is 0.6 m from the pillar axis with radius 0.339 (EPFL Iris): 0.139 m into it;
    # agents 20 and 30 are 0.5 m apart with radii 0.3 each: 0.1 m overlap.
    positions = np.array([[5.6, 5.0, 2.0], [1.0, 1.0, 1.0], [1.5, 1.0, 1.0]])
    report = check_swarm_collisions(world, positions, np.array([0.339, 0.3, 0.3]), agent_ids=np.array([10, 20, 30]))
    obstacle, agent = report.events
    assert (obstacle.kind, obstacle.agent_id, obstacle.obstacle_kind, obstacle.obstacle_index) == (
        "obstacle",
        10,
        "cylinder",
        0,
    )
    assert obstacle.penetration_m == pytest.approx(0.139)
    assert obstacle.position_m == (5.6, 5.0, 2.0) and obstacle.other_agent_id is None
    assert (agent.kind, agent.agent_id, agent.other_agent_id) == ("agent", 20, 30)
    assert agent.penetration_m == pytest.approx(0.1)
    assert agent.other_position_m == (1.5, 1.0, 1.0)
    np.testing.assert_array_equal(report.nearest_agent_index, [2, 2, 1])


def test_empty_world_and_single_agent():
    world = World(bounds=AxisAlignedBox(np.zeros(3), np.ones(3)))
    report = check_swarm_collisions(world, np.array([[0.5, 0.5, 0.5]]), 0.1)
    assert report.events == ()
    assert np.isinf(report.obstacle_clearance_m[0]) and np.isinf(report.agent_clearance_m[0])
    assert report.nearest_agent_index[0] == -1


def test_bad_input_is_rejected():
    world = World(bounds=AxisAlignedBox(np.zeros(3), np.ones(3)))
    with pytest.raises(ValueError, match="shape"):
        check_swarm_collisions(world, np.zeros((3, 2)), 0.1)
    with pytest.raises(ValueError, match="radii_m"):
        check_swarm_collisions(world, np.zeros((3, 3)), -0.1)


def test_a_track_counts_each_entry_once():
    world = World(
        bounds=AxisAlignedBox(np.zeros(3), np.array([10.0, 10.0, 4.0])),
        cylinders=Cylinders(np.array([[5.0, 5.0]]), np.array([0.4]), np.zeros(1), np.array([4.0])),
    )
    # Agent 0 passes through the pillar once; agents 1 and 2 touch twice (0.5 m apart, radii 0.3).
    x = np.linspace(3.0, 7.0, 9)
    track = np.zeros((9, 3, 3))
    track[:, 0] = np.stack([x, np.full(9, 5.0), np.full(9, 2.0)], axis=1)
    track[:, 1] = [1.0, 1.0, 1.0]
    track[:, 2] = [[1.0 + (0.5 if k in (2, 3, 6) else 2.0), 1.0, 1.0] for k in range(9)]
    collisions = track_collisions(world, track, np.array([0.1, 0.3, 0.3]))
    np.testing.assert_array_equal(collisions.obstacle_entries, [1, 0, 0])
    np.testing.assert_array_equal(collisions.agent_entries, [[0, 0, 0], [0, 0, 2], [0, 2, 0]])
    assert collisions.obstacle_clearance_m.shape == (9, 3) and np.isinf(collisions.centre_distance_m[:, 1, 1]).all()


def test_an_unknown_position_collides_with_nothing_at_any_swarm_size():
    world = World(bounds=AxisAlignedBox(np.zeros(3), np.array([20.0, 20.0, 4.0])))
    for count in (5, DENSE_PAIR_LIMIT + 10):
        positions = np.stack([np.arange(count) * 1.0, np.zeros(count), np.ones(count)], axis=1)
        positions[1] = [0.1, 0.0, 1.0]  # touching agent 0
        positions[2] = np.nan
        report = check_swarm_collisions(world, positions, 0.1)
        np.testing.assert_array_equal(np.flatnonzero(report.colliding), [0, 1])
        assert np.isinf(report.agent_clearance_m[2]) and report.nearest_agent_index[2] == -1
