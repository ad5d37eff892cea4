"""The quaternion-convention check accounts for the nominal model's rotor drag (literature Crazyflie)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.control.references.curves import Circle
from gcs.sim2real import synthetic
from gcs.sim2real.data import NominalModel, prepare_flight
from gcs.vehicle import load_vehicle

pytestmark = pytest.mark.unit

CIRCLE_SPEED_M_S = 0.6
CIRCLE_RADIUS_M = 0.5


def test_a_tilted_steady_crazyflie_circle_is_not_a_quaternion_error(monkeypatch) -> None:
    vehicle = load_vehicle("crazyflie2")
    circle = Circle(radius_m=CIRCLE_RADIUS_M, centre=np.array([0.0, 0.0, 1.0]), speed_m_s=CIRCLE_SPEED_M_S,
                    ramp_time_s=1.0)
    monkeypatch.setattr(synthetic, "pattern_references", lambda pattern, rng: [circle])
    [[log]] = synthetic.fly(vehicle, [synthetic.FlightJob("circle")], duration_s=12.0, rng=np.random.default_rng(3))
    nominal = NominalModel.from_vehicle(vehicle)
    drag_share = 4 * nominal.rotor_drag_coefficient * vehicle.hover_rotor_speed_rad_s / vehicle.mass_kg
    assert drag_share * CIRCLE_SPEED_M_S > 0.3  # the drag is a sizeable lean: the case that was rejected
    flight = prepare_flight(log, nominal=nominal)  # raised "lean the thrust by a steady ..." before
    assert flight.index.size > 100
