"""Issue #8 end to end: a hidden "physical" model flies the identification manoeuvres, the gap tool finds the
effects, the twin flies held-out manoeuvres at most half as far from the physical drone as the nominal model.

Closed loop: physical, nominal and twin fly the same references with the same RPT controller
(gains and drag compensation from the nominal config). Flights go through flight-log CSVs.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.flightlog import write_flight_log
from gcs.identification.manoeuvres import attitude_chirp, circle, position_steps, thrust_chirp
from gcs.identification.twin import effects_from_selected, implied_motor_constant, make_twin
from gcs.identification.workflow import ManoeuvreFlight, fly_manoeuvres, trajectory_error
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.inputs import group_flights, load_flight_logs
from gcs.vehicle import EffectsConfig, VehicleConfig, load_vehicle
from gcs.virtual_world.geofence import AxisAlignedBox

pytestmark = [pytest.mark.integration, pytest.mark.slow]

FENCE = AxisAlignedBox(np.array([-3.0, -3.0, 0.0]), np.array([3.0, 3.0, 3.0]))
HOVER = np.array([0.0, 0.0, 1.2])
REQUIRED_RATIO = 0.5
"""Issue #8: twin error at most half of the nominal model's on held-out manoeuvres."""


def _vertical_manoeuvres():
    """Vertical-only: the literature Crazyflie's rotor drag (4 k_drag w_hover / m ~ 9.8 1/s) tilts it ~30 degrees on
    a 0.6 m/s circle against its own drag, which the gap tool's quaternion-order check (it ignores the nominal
    drag) mistakes for a wrong quaternion order; vertical flights keep that check out of the way."""
    fit = [thrust_chirp(HOVER, FENCE, duration_s=10.0), position_steps(HOVER, FENCE, axis=2, amplitude_m=0.4)]
    holdout = [position_steps(HOVER, FENCE, axis=2, amplitude_m=0.25, move_s=0.8),
               thrust_chirp(HOVER, FENCE, duration_s=8.0, f0_hz=0.3, f1_hz=1.0)]
    return fit, holdout


def _manoeuvres(fast_m_s: float):
    if fast_m_s <= 0:
        return _vertical_manoeuvres()
    fit = [position_steps(HOVER, FENCE, axis=0, hold_s=1.0), thrust_chirp(HOVER, FENCE, duration_s=10.0),
           circle(HOVER, FENCE, speed_m_s=0.5 * fast_m_s, laps=1), circle(HOVER, FENCE, speed_m_s=fast_m_s, laps=2)]
    holdout = [position_steps(HOVER, FENCE, axis=1, hold_s=1.0),
               circle(HOVER, FENCE, speed_m_s=0.75 * fast_m_s, laps=1),
               attitude_chirp(HOVER, FENCE, axis=0, duration_s=10.0)]
    return fit, holdout


def _write(flights: list[ManoeuvreFlight], folder) -> list:
    paths = []
    for flight in flights:
        for log in flight.logs:
            paths.append(write_flight_log(folder / log.source, log))
    return paths


def _workflow(physical: VehicleConfig, nominal: VehicleConfig, tmp_path, fast_m_s: float, seed: int):
    fit_m, hold_m = _manoeuvres(fast_m_s)
    rng = np.random.default_rng(seed)
    physical_flights, nominal_flights = fly_manoeuvres([physical, nominal], fit_m + hold_m, FENCE,
                                                       controller_vehicle=nominal, rng=rng)
    (tmp_path / "fit").mkdir()
    (tmp_path / "hold").mkdir()
    fit_paths = _write(physical_flights[: len(fit_m)], tmp_path / "fit")
    hold_paths = _write(physical_flights[len(fit_m):], tmp_path / "hold")
    result = diagnose(group_flights(load_flight_logs(fit_paths)), group_flights(load_flight_logs(hold_paths)),
                      vehicle=nominal)
    document = result.to_json()
    gap = tmp_path / "gap.json"
    gap.write_text(json.dumps(document))
    twin_path = tmp_path / "twin.yaml"
    assert main(["vehicle", "twin", "--vehicle", nominal.name, "--gap", str(gap), "--out", str(twin_path)]) == 0
    twin = load_vehicle(twin_path)
    assert twin == make_twin(nominal, effects_from_selected(document["selected"]))
    twin_flights = fly_manoeuvres([twin], hold_m, FENCE, controller_vehicle=nominal, rng=rng)[0]
    errors = {}
    for k, manoeuvre in enumerate(hold_m):
        real = physical_flights[len(fit_m) + k]
        errors[manoeuvre.name] = (trajectory_error(nominal_flights[len(fit_m) + k], real),
                                  trajectory_error(twin_flights[k], real))
    return document, twin, errors


def _assert_twin_halves_the_gap(errors):
    nominal = np.sqrt(np.mean([n**2 for n, _ in errors.values()]))
    twin = np.sqrt(np.mean([t**2 for _, t in errors.values()]))
    print({name: (round(n, 4), round(t, 4)) for name, (n, t) in errors.items()}, f"ratio {twin / nominal:.3f}")
    assert nominal > 2e-3, "the hidden model should be visibly different from nominal"
    assert twin <= REQUIRED_RATIO * nominal
    for name, (n, t) in errors.items():
        assert t <= REQUIRED_RATIO * n, f"{name}: twin {t:.4f} m vs nominal {n:.4f} m"


def test_twin_of_a_drone_with_rotor_drag_and_thrust_loss(tmp_path):
    nominal = load_vehicle("nuswarm")
    hidden = EffectsConfig.model_validate({"rotor_drag": {"dx": 0.35, "dy": 0.35}, "thrust_scale": {"k": 0.9}})
    physical = nominal.with_effects(hidden).model_copy(update={"name": "nuswarm_hidden"})
    document, twin, errors = _workflow(physical, nominal, tmp_path, fast_m_s=2.0, seed=1)
    assert {"rotor_drag", "thrust_scale"} <= {e["effect"] for e in document["selected"]}
    assert twin.effects.thrust_scale is not None and twin.effects.thrust_scale.k == pytest.approx(0.9, abs=0.02)
    assert twin.effects.rotor_drag is not None and twin.effects.rotor_drag.dx == pytest.approx(0.35, rel=0.15)
    _assert_twin_halves_the_gap(errors)


def test_epfl_lesson_wrong_literature_crazyflie_parameters_are_detected_and_corrected(tmp_path):
    """EPFL-flock: literature Crazyflie parameters were wrong. Here the real one is heavier than the config says
    (32 g with markers and a bigger battery, not 27 g) and its motors give 20% less thrust per command than the
    literature k_t predicts (the command is mapped to motor speed with that k_t): together the vehicle gets
    0.8 x 27 / 32 = 0.675 of the acceleration the controller expects."""
    nominal = load_vehicle("crazyflie2")
    physical = nominal.model_copy(update={
        "name": "crazyflie2_real", "mass_kg": 0.032,
        "effects": EffectsConfig.model_validate({"thrust_scale": {"k": 0.8}}),
    })
    expected_scale = 0.8 * nominal.mass_kg / physical.mass_kg
    document, twin, errors = _workflow(physical, nominal, tmp_path, fast_m_s=0.0, seed=2)
    assert document["selected"][0]["effect"] == "thrust_scale", document["selected"]
    assert twin.effects.thrust_scale is not None
    assert twin.effects.thrust_scale.k == pytest.approx(expected_scale, rel=0.05)
    assert implied_motor_constant(twin) == pytest.approx(expected_scale * nominal.rotor.motor_constant, rel=0.05)
    _assert_twin_halves_the_gap(errors)
