"""Flight samples are chosen from the data (thrust and motion), not from a land detector or a height threshold;
what is left out is listed per file with its rule (issue 14)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gcs.sim2real.data import prepare_flight
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.segments import select_airborne
from gcs.types import GRAVITY_M_S2
from tests.unit.gap_helpers import flatness_log

pytestmark = pytest.mark.unit

DT = 0.02


def _takeoff_flight_landing(thrust_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, thrust acceleration T/m and specific force |a + g| of: 2 s on the ground with the thrust ramping
    from idle to just under the weight, 20 s of flight, touchdown and the thrust ramping down for 2 s.
    The thrust acceleration is what the log says: the vehicle produces `thrust_scale` times it."""
    t = np.arange(0.0, 24.0, DT)
    rng = np.random.default_rng(0)
    specific = GRAVITY_M_S2 + 0.3 * np.sin(1.3 * t) + rng.normal(0, 0.1, t.shape)
    produced = specific.copy()
    ground_before, ground_after = t < 2.0, t >= 22.0
    produced[ground_before] = np.linspace(0.1, 0.97, ground_before.sum()) * GRAVITY_M_S2
    produced[ground_after] = np.linspace(0.97, 0.1, ground_after.sum()) * GRAVITY_M_S2
    specific[ground_before | ground_after] = GRAVITY_M_S2 + rng.normal(0, 0.1, (ground_before | ground_after).sum())
    return t, produced / thrust_scale, specific


@pytest.mark.parametrize("thrust_scale", [1.0, 1.5, 0.7])
def test_ground_contact_and_transients_are_found_whatever_the_thrust_calibration(thrust_scale):
    t, thrust, specific = _takeoff_flight_landing(thrust_scale)
    segmentation = select_airborne(t, DT, thrust, specific, height=None)
    rules = {e.rule: e for e in segmentation.exclusions}
    assert set(rules) == {"ground_contact", "takeoff_landing_transient"}
    assert segmentation.support_level == pytest.approx(1.0 / thrust_scale, rel=0.02)
    excluded = segmentation.excluded
    assert not excluded[(t > 2.3) & (t < 21.7)].any(), "no flight sample is left out"
    assert excluded[t < 1.6].all() and excluded[t > 22.4].all()
    # The transient (thrust between half and nearly the flight level, still on the ground) is its own rule.
    transient = rules["takeoff_landing_transient"]
    assert transient.spans_s[0][1] == pytest.approx(2.0, abs=0.25)


def test_a_log_that_idles_on_the_ground_most_of_the_time_still_finds_its_flight():
    t = np.arange(0.0, 50.0, DT)
    specific = np.full(t.shape, GRAVITY_M_S2)
    thrust = np.full(t.shape, GRAVITY_M_S2)
    idle = t < 40.0  # 40 s at idle thrust on the ground, then 10 s of flight
    thrust[idle] = 0.1 * GRAVITY_M_S2
    segmentation = select_airborne(t, DT, thrust, specific, height=None)
    assert segmentation.support_level == pytest.approx(1.0)
    assert segmentation.excluded[idle].all() and not segmentation.excluded[t > 40.5].any()


def test_a_hard_descent_with_little_thrust_is_flight_not_ground():
    t = np.arange(0.0, 10.0, DT)
    thrust = np.full(t.shape, GRAVITY_M_S2)
    specific = np.full(t.shape, GRAVITY_M_S2)
    falling = (t > 4.0) & (t < 5.0)
    thrust[falling] = 0.2 * GRAVITY_M_S2  # the vehicle drops: little thrust, little specific force
    specific[falling] = 0.2 * GRAVITY_M_S2
    assert not select_airborne(t, DT, thrust, specific, height=None).excluded.any()


def test_take_off_and_landing_kept_in_a_log_are_left_out_and_listed(rng):
    """A drag flight whose log starts and ends on the floor with the motors idling: the fit is not poisoned."""
    flight = flatness_log("circle", rng, drag_1_s=0.4, duration_s=24.0)
    ground = (flight.t < 2.0) | (flight.t > 22.0)
    position = flight.position.copy()
    position[ground] = position[ground] * np.array([1.0, 1.0, 0.0]) + rng.normal(0, 1e-3, (ground.sum(), 3))
    quaternion = flight.quaternion.copy()
    quaternion[ground] = np.array([1.0, 0.0, 0.0, 0.0])
    thrust = flight.thrust.copy()
    thrust[ground] = 0.15 * flight.mass * GRAVITY_M_S2
    kept = replace(flight, position=position, quaternion=quaternion, thrust=thrust, meta={"mass": flight.mass,
                                                                                       "height_above_ground": False})
    data = prepare_flight(kept)
    rules = {e.rule for e in data.exclusions}
    assert "ground_contact" in rules and "below_ground_plane" not in rules  # the height says nothing here
    assert not np.any((data.t[data.index] < 2.0) | (data.t[data.index] > 22.0))
    others = [flatness_log(k, rng, drag_1_s=0.4) for k in ("sway", "circle")]
    result = diagnose([[kept], [others[0]]], [[others[1]]])
    assert result.selected[0] == "rotor_drag"
    assert result.selection.final.effect_params("rotor_drag")["dx"] == pytest.approx(0.4, rel=0.05)
    record = result.to_json()["files"][0]
    assert record["source"] == kept.source and {e["rule"] for e in record["exclusions"]} >= {"ground_contact"}


def test_stale_rows_are_interpolated_over_and_long_holes_left_out(rng):
    log = flatness_log("sway", rng)
    rows = np.arange(len(log))
    stale = (rows % 5 == 4)  # every fifth row repeats the previous one (a logger storing an unchanged record)
    stale[500:520] = True  # and one run of 20 repeated rows: a 0.2 s hole
    source = np.where(stale, 0, rows)
    source = np.maximum.accumulate(source)

    def repeat(values: np.ndarray) -> np.ndarray:
        return values[source]

    stuck = replace(log, position=repeat(log.position), quaternion=repeat(log.quaternion), thrust=repeat(log.thrust))
    data = prepare_flight(stuck)
    rules = {e.rule: e for e in data.exclusions}
    assert rules["stale_rows"].samples > 0.15 * len(log)
    gap = rules["data_gap"]
    assert gap.spans_s[0][0] == pytest.approx(log.t[499] - log.t[0], abs=0.05)
    assert gap.seconds == pytest.approx(0.2, abs=0.05)
    assert not np.any((data.t[data.index] > 4.9) & (data.t[data.index] < 5.3))
