"""Controller registry and gain files: shipped configs load, bad ones fail naming the field."""

from __future__ import annotations

import re

import pytest
import yaml

from gcs.config_files import ConfigError, available_configs, config_dir
from gcs.control import Controller, available_controllers, load_controller_config, make_controller
from gcs.vehicle import VehicleParams, load_vehicle

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def nuswarm() -> VehicleParams:
    return VehicleParams.repeat(load_vehicle("nuswarm"), 1)


def test_registry_lists_the_four_controllers_default_first():
    assert available_controllers() == ["rpt", "bounded", "geometric", "pd"]


@pytest.mark.parametrize("preset", available_configs("controllers"))
def test_every_shipped_controller_config_loads_and_builds(preset, nuswarm):
    name = yaml.safe_load((config_dir("controllers") / f"{preset}.yaml").read_text())["controller"]
    controller = make_controller(name, nuswarm, preset)
    assert isinstance(controller, Controller)
    assert controller.name == name


def test_each_controller_has_a_default_config_file(nuswarm):
    for name in available_controllers():
        assert make_controller(name, nuswarm).config == load_controller_config(name, name)


def test_unknown_controller_is_refused(nuswarm):
    with pytest.raises(ValueError, match="unknown controller 'lqr'; available: rpt"):
        make_controller("lqr", nuswarm)


def _rpt_data() -> dict:
    return load_controller_config("rpt").model_dump()


@pytest.mark.parametrize(
    ("mutate", "field", "reason"),
    [
        (lambda d: d.update(gain=1.0), "gain", "Extra inputs are not permitted"),
        (lambda d: d["xy"].update(eps=0.0), "xy.eps", "greater than 0"),
        (lambda d: d["z"].update(k_i=-1.0), "z.k_i", "greater than or equal to 0"),
        (lambda d: d["xy"].pop("zeta"), "xy.zeta", "Field required"),
        (lambda d: d.update(max_tilt_rad=2.0), "max_tilt_rad", "less than"),
        (lambda d: d.update(drag_coefficients_1_s=[0.5]), "drag_coefficients_1_s.1", "Field required"),
        (lambda d: d.update(controller="pd"), "controller", "'rpt'"),
    ],
)
def test_bad_rpt_file_names_file_field_and_reason(tmp_path, nuswarm, mutate, field, reason):
    data = _rpt_data()
    mutate(data)
    path = tmp_path / "bad_rpt.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as error:
        make_controller("rpt", nuswarm, path)
    message = str(error.value)
    assert str(path) in message and f"field {field!r}" in message and reason in message


@pytest.mark.parametrize(
    ("name", "data", "field"),
    [
        ("pd", {"position_gain_1_s2": [1, 1, -1], "velocity_gain_1_s": [1, 1, 1]}, "position_gain_1_s2.2"),
        ("pd", {"position_gain_1_s2": [1, 1], "velocity_gain_1_s": [1, 1, 1]}, "position_gain_1_s2.2"),
        ("geometric", {"attitude_gain_n_m_rad": 0.0}, "attitude_gain_n_m_rad"),
        ("geometric", {"reference_inertia_kg_m2": [1, 1]}, "reference_inertia_kg_m2.2"),
        (
            "bounded",
            {"outer_bound_m_s2": 1, "inner_bound_m_s2": 1, "position_gain_1_m": 1, "velocity_gain_s_m": "fast"},
            "velocity_gain_s_m",
        ),
        ("bounded", {"outer_bound_m_s2": 1}, "inner_bound_m_s2"),
    ],
)
def test_bad_mapping_config_names_the_field(nuswarm, name, data, field):
    with pytest.raises(ConfigError, match=re.escape(f"{name} controller config: field {field!r}")):
        make_controller(name, nuswarm, data)


def test_missing_preset_lists_the_known_ones(nuswarm):
    with pytest.raises(ConfigError, match=r"known: .*rpt"):
        make_controller("rpt", nuswarm, "no_such_preset")
