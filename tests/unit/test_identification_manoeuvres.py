"""Identification manoeuvres (issue #8): smooth, inside the geofence, hover to hover; a campaign RPT tracks."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.control import make_controller
from gcs.headless.loop import fly
from gcs.identification.campaign import Campaign
from gcs.identification.manoeuvres import (
    Manoeuvre,
    attitude_chirp,
    circle,
    circles,
    ground_passes,
    hover_hold,
    position_steps,
    stacked_pair,
    standard_library,
    thrust_chirp,
)
from gcs.sim_agents import Simulator
from gcs.types import QuadState
from gcs.vehicle import load_vehicle
from gcs.virtual_world.geofence import AxisAlignedBox

pytestmark = pytest.mark.unit

FENCE = AxisAlignedBox(np.array([-3.0, -3.0, 0.0]), np.array([3.0, 3.0, 3.0]))
HOVER = np.array([0.0, 0.0, 1.2])
DT = 1e-3


def _all_manoeuvres() -> list[Manoeuvre]:
    return [*standard_library(HOVER, FENCE), stacked_pair(np.array([0.5, 0.5, 0.8]), FENCE)]


@pytest.mark.parametrize("manoeuvre", _all_manoeuvres(), ids=lambda m: m.name)
def test_derivatives_are_consistent(manoeuvre):
    t = np.arange(-0.5, manoeuvre.duration_s + 0.5, DT)
    s = manoeuvre.sample(t)
    for value, derivative, name in ((s.position, s.velocity, "velocity"), (s.velocity, s.acceleration, "acceleration"),
                                    (s.acceleration, s.jerk, "jerk")):
        quotient = np.diff(value, axis=0) / DT
        midpoint = 0.5 * (derivative[1:] + derivative[:-1])
        error = np.linalg.norm(quotient - midpoint, axis=-1)
        scale = 1.0 + float(np.max(np.abs(derivative)))
        # Jerk jumps where a rest-to-rest move starts (the quintic's s''' != 0 at u = 0): allow those few samples.
        bound = np.percentile(error, 99.5) if name == "jerk" else np.max(error)
        assert bound < 1e-2 * scale, f"{manoeuvre.name}: {name} inconsistent with its integral ({bound:.3g})"


@pytest.mark.parametrize("manoeuvre", _all_manoeuvres(), ids=lambda m: m.name)
def test_inside_geofence_and_hover_to_hover(manoeuvre):
    manoeuvre.check(FENCE)
    t = np.linspace(0.0, manoeuvre.duration_s, 2000)
    assert np.all(FENCE.contains(manoeuvre.sample(t).position.reshape(-1, 3)))
    for time in (0.0, manoeuvre.duration_s):
        s = manoeuvre.sample(time)
        assert np.allclose(s.velocity, 0.0, atol=1e-9) and np.allclose(s.acceleration, 0.0, atol=1e-9)
    assert np.allclose(manoeuvre.start_positions, manoeuvre.end_positions, atol=1e-9)


def test_circles_increase_in_speed_and_ground_passes_go_low():
    speeds = []
    for m in circles(HOVER, FENCE):
        t = np.linspace(0.0, m.duration_s, 3000)
        speeds.append(float(np.max(np.linalg.norm(m.sample(t).velocity, axis=-1))))
    assert len(speeds) >= 3 and speeds == sorted(speeds)
    assert speeds[0] == pytest.approx(0.5, rel=1e-3)
    ground = ground_passes(HOVER, FENCE)
    heights = ground.sample(np.linspace(0.0, ground.duration_s, 4000)).position[..., 2]
    assert float(np.min(heights)) == pytest.approx(0.15, abs=1e-6)


def test_stacked_pair_crosses_over():
    pair = stacked_pair(np.array([0.0, 0.0, 0.8]), FENCE, separation_m=0.6)
    p = pair.sample(np.linspace(0.0, pair.duration_s, 4000)).position  # (T, 2, 3)
    lateral = np.linalg.norm(p[:, 1, :2] - p[:, 0, :2], axis=-1)
    assert float(np.min(lateral)) < 0.01
    assert np.allclose(p[:, 1, 2] - p[:, 0, 2], 0.6)


@pytest.mark.parametrize(
    ("build", "reason"),
    [
        (lambda: circle(np.array([2.5, 0.0, 1.2]), FENCE, speed_m_s=1.0, radius_m=3.0), "leaves the geofence"),
        (lambda: ground_passes(np.array([2.0, 0.0, 1.2]), FENCE, length_m=1.5), "leaves the geofence"),
        (lambda: position_steps(np.array([0.0, 0.0, 2.9]), FENCE, axis=2, amplitude_m=0.3), "leaves the geofence"),
        (lambda: thrust_chirp(np.array([0.0, 0.0, 0.02]), FENCE), "leaves the geofence"),
        (lambda: hover_hold(np.array([0.0, 0.0, 3.5]), FENCE), "leaves the geofence"),
    ],
)
def test_refuses_manoeuvres_outside_the_geofence(build, reason):
    with pytest.raises(ValueError, match=reason):
        build()


def test_refuses_a_manoeuvre_that_does_not_start_in_a_hover():
    from gcs.control.references import Circle

    moving = Manoeuvre("bad", (Circle(radius_m=0.5, centre=HOVER, speed_m_s=1.0, ramp_time_s=0.0),), 5.0, "circle")
    with pytest.raises(ValueError, match="not hovering at its start"):
        moving.check(FENCE)


def test_campaign_sequences_with_gaps_and_refuses_bad_agents():
    steps = [(hover_hold(HOVER, FENCE, duration_s=2.0), (0,)), (position_steps(HOVER, FENCE), (1,))]
    starts = np.array([[0.0, 0.0, 1.2], [1.0, 1.0, 1.0]])
    campaign = Campaign.build(starts, steps, FENCE)
    assert [s.name for s in campaign.segments] == ["hover", "steps_x"]
    first, second = campaign.segments
    assert second.start_s == pytest.approx(first.end_s)
    # While agent 1 flies its steps, agent 0 holds still.
    t = np.linspace(second.manoeuvre_start_s, second.manoeuvre_end_s, 200)
    s = campaign.sample(t)
    assert np.allclose(s.position[:, 0], HOVER) and np.ptp(s.position[:, 1, 0]) > 1.0
    with pytest.raises(ValueError, match="distinct indices below 2"):
        Campaign.build(starts, [(hover_hold(HOVER, FENCE), (2,))], FENCE)
    with pytest.raises(ValueError, match="flies 2 agent"):
        Campaign.build(starts, [(stacked_pair(HOVER, FENCE), (0,))], FENCE)


@pytest.mark.slow
def test_campaign_flown_with_rpt_tracks():
    """A compact campaign of every kind of pattern, two agents, on the NUSwarm model with RPT (~40 s flown)."""
    fence = FENCE
    steps = [
        (position_steps(HOVER, fence, axis=0, hold_s=0.5), (0,)),
        (thrust_chirp(HOVER, fence, duration_s=5.0), (0,)),
        (attitude_chirp(HOVER, fence, axis=1, duration_s=5.0), (0,)),
        (circle(HOVER, fence, speed_m_s=2.0, radius_m=0.8, laps=1, ramp_time_s=1.5), (0,)),
        (ground_passes(HOVER, fence, heights_m=(0.15,), pass_s=2.0, hold_s=0.5), (0,)),
        (stacked_pair(np.array([0.0, 1.5, 0.8]), fence, crossings=2, cross_s=2.5, hold_s=0.5), (1, 0)),
    ]
    starts = np.array([[0.0, 0.0, 1.2], [0.0, 1.5, 0.8]])
    campaign = Campaign.build(starts, steps, fence, gap_s=0.5)
    assert campaign.duration_s < 60.0
    vehicle = load_vehicle("nuswarm")
    rest = QuadState.at_rest(starts)
    state = QuadState(rest.position, rest.velocity, rest.quaternion, rest.body_rates,
                      np.full((2, 4), vehicle.hover_rotor_speed_rad_s))
    sim = Simulator(vehicle, 2, initial_state=state)
    record = fly(sim, make_controller("rpt", sim.params), campaign, campaign.duration_s)
    error = record.position_error()
    assert float(np.max(error)) < 0.1, f"max tracking error {np.max(error):.3f} m"
    assert float(np.sqrt(np.mean(error**2))) < 0.02
    assert np.all(record.position[..., 2] > 0.1)
