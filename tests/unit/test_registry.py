"""The generic component registry behind planners and controllers: names, factories, configs with reasons."""

from __future__ import annotations

from typing import Literal

import pytest
from pydantic import BaseModel, ConfigDict

from gcs.config_files import ConfigError
from gcs.control.registry import CONTROLLERS
from gcs.planning.registry import PLANNERS
from gcs.registry import Registry

pytestmark = pytest.mark.unit


class _Config(BaseModel):
    model_config = ConfigDict(extra="forbid")
    widget: Literal["spinner"] = "spinner"
    speed_m_s: float = 1.0


def test_names_default_first_and_unknown_names_listed():
    entries = {"spinner": (_Config, dict), "alpha": (_Config, list)}
    registry = Registry(kind="widgets", field="widget", default="spinner", entries=entries)
    assert registry.available() == ["spinner", "alpha"]
    assert registry.factory("alpha") is list
    with pytest.raises(ValueError, match="unknown widget 'gear'; available: spinner, alpha"):
        registry.factory("gear")
    with pytest.raises(ValueError, match="default widget 'gear' is not registered"):
        Registry(kind="widgets", field="widget", default="gear", entries={"spinner": (_Config, dict)})


def test_a_mapping_config_is_validated_with_field_and_reason():
    registry = Registry(kind="widgets", field="widget", default="spinner", entries={"spinner": (_Config, dict)})
    assert registry.load_config("spinner", {"speed_m_s": 2.0}).speed_m_s == 2.0
    with pytest.raises(ConfigError, match="spinner widget config: field 'speed_m_s'"):
        registry.load_config("spinner", {"speed_m_s": "fast"})


def test_planners_and_controllers_are_registries_of_the_shipped_configs():
    assert PLANNERS.available()[0] == "pipeline" and CONTROLLERS.available()[0] == "rpt"
    for registry in (PLANNERS, CONTROLLERS):
        for name in registry.available():
            assert getattr(registry.load_config(name), registry.field) == name
