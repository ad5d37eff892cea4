"""Input checks that cannot mistake physics for a unit error (issue 14): the attitude convention is decided by
comparing readings on the data, and only what is certainly broken is refused."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gcs.flightlog import FlightLogError
from gcs.frames import quat_enu_flu_to_ned_frd
from gcs.geometry import quat_conjugate
from gcs.sim2real.checks import DOCUMENTED, check_flight
from gcs.sim2real.data import prepare_flight
from gcs.sim2real.diagnose import diagnose
from tests.unit.gap_helpers import flatness_log

pytestmark = pytest.mark.unit

STEADY_WIND_M_S2 = (4.0, 2.0, 0.0)  # 4.5 m/s^2 horizontal: a 24.5 deg lean in hover


def test_a_steady_wind_lean_is_physics_not_a_quaternion_error(rng):
    logs = [flatness_log(kind, rng, wind_m_s2=STEADY_WIND_M_S2) for kind in ("sway", "circle", "sway")]
    flight = check_flight(prepare_flight(logs[0]))  # refused before: "lean the thrust by a steady 4.5 m/s^2"
    assert flight.checks["attitude_convention"]["used"] == DOCUMENTED
    assert flight.warnings == ()
    result = diagnose([[logs[0]], [logs[1]]], [[logs[2]]])
    assert result.selected[0] == "wind"
    fitted = result.selection.final.effect_params("wind")
    assert (fitted["ax"], fitted["ay"]) == pytest.approx(STEADY_WIND_M_S2[:2], rel=0.03)


def test_strong_linear_drag_is_physics_not_a_quaternion_error(rng):
    logs = [flatness_log(kind, rng, drag_1_s=1.2) for kind in ("circle", "sway", "circle")]
    check_flight(prepare_flight(logs[0]))  # refused before: "correlation ... between measured and thrust-tilt"
    result = diagnose([[logs[0]], [logs[1]]], [[logs[2]]])
    assert result.selected[0] == "rotor_drag"
    fitted = result.selection.final.effect_params("rotor_drag")
    assert (fitted["dx"], fitted["dy"]) == pytest.approx((1.2, 1.2), rel=0.05)


@pytest.mark.parametrize(
    ("misread", "reading"),
    [
        (lambda q: np.roll(q, -1, axis=1), "x, y, z, w order"),
        (quat_conjugate, "world->body \\(conjugate\\)"),
        (quat_enu_flu_to_ned_frd, "body\\(FRD\\)->world\\(NED\\)"),
    ],
    ids=["xyzw", "world-to-body", "ned-frd"],
)
def test_a_wrong_convention_is_refused_naming_the_reading_that_explains_the_motion(rng, misread, reading):
    log = flatness_log("sway", rng, source="f.csv")
    with pytest.raises(FlightLogError, match=rf"f\.csv: columns 'qw,qx,qy,qz' read as {reading} explain"):
        check_flight(prepare_flight(replace(log, quaternion=misread(log.quaternion))))


def test_a_reading_that_wins_by_explaining_nothing_is_a_warning_not_a_refusal(rng):
    """Gusts the vehicle rejects by tilting: the measured acceleration is noise, the documented reading
    predicts the tilt the gusts need. A reading that loses the tilt leaves less residual, but it explains
    none of the motion either: the log is used as documented, with a warning."""
    log = flatness_log("hover", rng, gust_m_s2=1.5)
    flight = check_flight(prepare_flight(log))
    readings = flight.checks["attitude_convention"]["readings"]
    assert readings["x, y, z, w order"]["residual_rms_m_s2"] < readings[DOCUMENTED]["residual_rms_m_s2"]
    assert flight.checks["attitude_convention"]["used"] == DOCUMENTED
    assert any("slightly better" in w for w in flight.warnings)


def test_a_thrust_mismatch_of_a_payload_is_a_warning_but_three_times_off_is_refused(rng):
    log = flatness_log("sway", rng, source="f.csv")
    payload = prepare_flight(replace(log, thrust=log.thrust * 1.6))  # 60 % heavier than the sidecar says
    assert any("1.60 x the thrust the motion needs" in w for w in payload.warnings)
    with pytest.raises(FlightLogError, match=r"f\.csv: column 'thrust' is 4\.00 x"):
        prepare_flight(replace(log, thrust=log.thrust * 4.0))


def test_time_in_milliseconds_is_refused(rng):
    log = flatness_log("sway", rng, source="f.csv")
    with pytest.raises(FlightLogError, match=r"f\.csv: column 't' has a median step of 10; it must be seconds"):
        prepare_flight(replace(log, t=log.t * 1000.0))


def test_velocity_columns_in_the_body_frame_are_refused_but_an_estimators_lag_is_not(rng):
    log = flatness_log("circle", rng, source="f.csv")
    velocity = np.gradient(log.position, log.t, axis=0)
    lagged = np.roll(velocity, 8, axis=0)  # 80 ms of estimator lag
    prepare_flight(replace(log, velocity=lagged))
    turned = np.stack([-velocity[:, 1], velocity[:, 0], velocity[:, 2]], axis=1)  # yawed by 90 deg (body frame)
    with pytest.raises(FlightLogError, match=r"f\.csv: columns 'vx,vy,vz' differ from the rate of change"):
        prepare_flight(replace(log, velocity=turned))


def test_quaternion_sign_flips_in_a_jittered_log_are_one_attitude(rng):
    log = flatness_log("sway", rng)
    jitter = log.t + rng.uniform(-0.002, 0.002, log.t.shape) * (np.arange(len(log)) % 2)  # resampled on read
    flipped = log.quaternion * np.where(np.arange(len(log)) % 7 == 3, -1.0, 1.0)[:, None]
    reference = prepare_flight(replace(log, t=jitter))
    data = prepare_flight(replace(log, t=jitter, quaternion=flipped))
    np.testing.assert_allclose(data.rotation, reference.rotation, atol=1e-12)
