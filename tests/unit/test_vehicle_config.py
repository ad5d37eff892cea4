"""Vehicle configs: the shipped files load; bad files fail naming the file, field and reason."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from gcs.config_files import ConfigError, available_configs
from gcs.types import GRAVITY_M_S2
from gcs.vehicle import VehicleParams, load_vehicle

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("name", available_configs("vehicles"))
def test_every_shipped_vehicle_loads(name):
    vehicle = load_vehicle(name)
    assert vehicle.name == name
    assert vehicle.max_thrust_n > vehicle.mass_kg * GRAVITY_M_S2


def test_table_values_of_nuswarm():
    vehicle = load_vehicle("nuswarm")
    assert vehicle.rotor.motor_constant == pytest.approx(2.9265e-7)
    assert vehicle.rotor.moment_constant_m == pytest.approx(0.016178)
    assert vehicle.rotor.max_rot_velocity_rad_s == 2700
    assert "mass_kg" in vehicle.assumed
    assert vehicle.hover_rotor_speed_rad_s == pytest.approx(math.sqrt(0.195 * GRAVITY_M_S2 / (4 * 2.9265e-7)))


def test_plus_allocation_is_gestelt_eq_10():
    params = VehicleParams.repeat(load_vehicle("nuswarm"), 1)
    L, km = 0.06, 0.016178
    expected = np.array(
        [[1, 1, 1, 1], [0, L, 0, -L], [-L, 0, L, 0], [km, -km, km, -km]],
        dtype=float,
    )
    np.testing.assert_allclose(params.allocation[0], expected, atol=1e-12)


def test_x_allocation_uses_arm_over_sqrt2():
    params = VehicleParams.repeat(load_vehicle("crazyflie2"), 1)
    a = 0.046 / math.sqrt(2)
    np.testing.assert_allclose(np.abs(params.allocation[0, 1:3]), a, rtol=1e-12)


def _write(tmp_path, mutate):
    data = yaml.safe_load(load_vehicle("nuswarm").model_dump_json())
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("mutate", "field", "reason"),
    [
        (lambda d: d.update(colour="red"), "colour", "Extra inputs are not permitted"),
        (lambda d: d.update(mass_kg=-0.1), "mass_kg", "greater than 0"),
        (lambda d: d.update(rotor_count=6), "(top level)", "only quadrotors"),
        (
            lambda d: d.update(layout={"type": "custom", "rotors": [{"x_m": 0.1, "y_m": 0.0, "direction": 1}] * 3}),
            "layout",
            "3 rotors",
        ),
        (
            lambda d: d.update(
                layout={
                    "type": "custom",
                    "rotors": [
                        {"x_m": 0.1, "y_m": 0.1, "direction": 1},
                        {"x_m": 0.1, "y_m": -0.1, "direction": -1},
                        {"x_m": -0.05, "y_m": 0.1, "direction": 1},
                        {"x_m": -0.05, "y_m": -0.1, "direction": -1},
                    ],
                }
            ),
            "layout",
            "centroid",
        ),
        (lambda d: d.update(layout={"type": "plus"}), "layout", "needs arm_length_m"),
        (lambda d: d["rotor"].update(max_rot_velocity_rad_s=100.0), "(top level)", "cannot hover"),
        (lambda d: d.update(assumed=["rotor.colour"]), "(top level)", "not a field"),
    ],
)
def test_bad_config_names_file_field_and_reason(tmp_path, mutate, field, reason):
    path = _write(tmp_path, mutate)
    with pytest.raises(ConfigError) as caught:
        load_vehicle(path)
    message = str(caught.value)
    assert str(path) in message
    assert repr(field) in message
    assert reason in message


def test_unknown_vehicle_name_lists_known():
    with pytest.raises(ConfigError, match=r"known: .*nuswarm"):
        load_vehicle("no_such_drone")


def test_heterogeneous_stack():
    params = VehicleParams.from_configs([load_vehicle("nuswarm"), load_vehicle("iris")])
    assert params.mass.tolist() == [0.195, 1.5]
    assert params.allocation.shape == (2, 4, 4)
    np.testing.assert_allclose(
        params.allocation @ params.allocation_inverse, np.broadcast_to(np.eye(4), (2, 4, 4)), atol=1e-9
    )
