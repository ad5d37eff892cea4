"""Olfati-Saber flocking (DESIGN §4.1): the law's properties, vectorized vs brute force, the EPFL pillar."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.headless.scenario import run_scenario
from gcs.headless.scenario_file import load_scenario
from gcs.planning import PlanningInput, make_planner
from gcs.planning.olfati_saber import FlockingLaw, bump, bump_derivative
from gcs.virtual_world.world_file import load_world

pytestmark = pytest.mark.unit

PILLAR_XY = np.array([10.0, 1.0])
COLLISION_FROM_AXIS_M = 0.739
"""EPFL-flock: pillar radius 0.4 m + Iris half span and blade (DESIGN §4.1)."""


def test_law_shape():
    law = FlockingLaw(1.0, 5.0, 2.0, 0.2, 1.0, 10.0)
    assert law.psi_prime(np.array(2.0)) == pytest.approx(0.0, abs=1e-12)  # zero at the lattice spacing d
    assert law.psi(np.array(2.0)) == pytest.approx(0.0, abs=1e-12)
    assert law.psi_prime(np.array(1.0)) < 0.0 < law.psi_prime(np.array(3.0))  # repel inside d, attract beyond
    s = np.linspace(0.0, 1.2, 1201)
    values = bump(s, 0.2, 1.0)
    assert np.all(values[s < 0.2] == 1.0) and np.all(values[s >= 1.0] == 0.0)
    assert np.max(np.abs(np.diff(values))) < 0.01  # continuous
    numeric = np.gradient(values, s)
    inner = (s > 0.21) & (s < 0.99)
    np.testing.assert_allclose(bump_derivative(s, 0.2, 1.0)[inner], numeric[inner], atol=1e-3)
    z = np.linspace(0.5, 9.5, 901)
    numeric_phi = np.gradient(bump(z / 10.0, 0.2, 1.0) * law.psi(z), z)
    np.testing.assert_allclose(law.phi(z)[1:-1], numeric_phi[1:-1], atol=2e-3)  # phi = d/dz [rho psi]


def test_vectorized_acceleration_matches_brute_force(rng):
    world = load_world("forest")
    planner = make_planner("olfati_saber", world, {"max_agents": 4, "perception_radius_m": 5.0}, count=40)
    position = np.column_stack([rng.uniform(-9, 9, 40), rng.uniform(-9, 9, 40), np.full(40, 1.5)])
    velocity = rng.normal(0, 1, (40, 3))
    goal = np.tile([9.0, 0.0, 1.5], (40, 1))
    fast = planner.acceleration(position, velocity, goal)
    law, c = planner.law, planner.config
    expected = np.zeros_like(position)
    for i in range(40):
        distance = np.linalg.norm(position - position[i], axis=1)
        distance[i] = np.inf
        for j in np.argsort(distance)[: c.max_agents]:
            if distance[j] < c.perception_radius_m:
                expected[i] += law.phi(distance[j]) * (position[j] - position[i]) / distance[j]
        to_goal = goal[i] - position[i]
        speed = c.v_migration_m_s * min(1.0, np.linalg.norm(to_goal) / c.slowdown_radius_m)
        expected[i] += c.c_vm * (speed * to_goal / np.linalg.norm(to_goal) - velocity[i])
        horizontal = to_goal * [1, 1, 0] / np.linalg.norm(to_goal * [1, 1, 0])
        cyl = world.cylinders
        for k in range(cyl.count):
            if cyl.signed_distance(position[i][None])[0, k] >= c.r0_m:
                continue
            beta = cyl.closest_points(position[i][None], np.array([k]))[0]
            d_o = np.linalg.norm(beta - position[i])
            gain = c.c_pm_obs * bump(d_o / c.r0_m, c.delta, c.k) * law.phi(d_o - c.d_m)
            expected[i] += gain * (beta - position[i]) / d_o
            g = beta + c.lambda_m * horizontal
            gap = np.linalg.norm(g - position[i])
            expected[i] += law.phi(gap - c.d_m) * (g - position[i]) / gap
    np.testing.assert_allclose(fast, expected, rtol=1e-9, atol=1e-9)


def test_commands_follow_the_documented_mapping():
    planner = make_planner("olfati_saber", load_world("empty"), {"zero_z_velocity": True}, count=2)
    position = np.array([[0.0, 0.0, 1.0], [3.0, 0.0, 1.2]])
    inputs = PlanningInput(0.0, position, np.zeros((2, 3)), np.zeros(2), np.tile([8.0, 0.0, 2.0], (2, 1)),
                           np.ones(2, bool), np.full(2, 0.1))  # fmt: skip
    planner.update(inputs)
    sample = planner.sample(0.05)
    np.testing.assert_allclose(sample.position, position + 0.05 * sample.velocity)
    assert np.all(sample.velocity[:, 2] == 0.0) and np.all(sample.acceleration[:, 2] == 0.0)
    assert np.all(sample.velocity[:, 0] > 0.0)  # migrating east


def _axis_distance(run) -> np.ndarray:
    return np.linalg.norm(run.position[..., :2] - PILLAR_XY, axis=-1).min(axis=0)


def test_epfl_table5_parameters_collide():
    run = run_scenario(load_scenario("epfl_pillar_table5"))
    assert np.min(_axis_distance(run)) < COLLISION_FROM_AXIS_M


@pytest.mark.slow
def test_epfl_table7_with_gamma_passes_and_regroups():
    run = run_scenario(load_scenario("epfl_pillar_table7"))
    assert np.all(_axis_distance(run) > COLLISION_FROM_AXIS_M)
    final = run.position[-1]
    gaps = np.linalg.norm(final[:, None] - final[None], axis=-1)[np.triu_indices(3, 1)]
    assert np.all(gaps < 2.0 * 1.5) and np.mean(gaps) == pytest.approx(2.0, abs=0.4)
