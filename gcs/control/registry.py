"""Controllers by name, configured from `configs/controllers/<name>.yaml` (STYLE 4, 8)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gcs.config_files import load_component_config
from gcs.control.base import Controller, ControllerConfig
from gcs.control.bounded import BoundedConfig, BoundedController
from gcs.control.geometric import GeometricConfig, GeometricController
from gcs.control.pd import PdConfig, PdController
from gcs.control.rpt import RptConfig, RptController
from gcs.vehicle import VehicleParams

DEFAULT_CONTROLLER = "rpt"

_REGISTRY: dict[str, tuple[type[ControllerConfig], type[Controller]]] = {
    "rpt": (RptConfig, RptController),
    "pd": (PdConfig, PdController),
    "geometric": (GeometricConfig, GeometricController),
    "bounded": (BoundedConfig, BoundedController),
}


def available_controllers() -> list[str]:
    """Names accepted by `make_controller`, the default first."""
    return [DEFAULT_CONTROLLER, *sorted(n for n in _REGISTRY if n != DEFAULT_CONTROLLER)]


def _entry(name: str) -> tuple[type[ControllerConfig], type[Controller]]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown controller {name!r}; available: {', '.join(available_controllers())}")
    return _REGISTRY[name]


def load_controller_config(name: str, config: str | Path | Mapping[str, Any] | None = None) -> ControllerConfig:
    """The validated gains of controller `name`.

    Args:
        name: a registered controller.
        config: None for the shipped `configs/controllers/<name>.yaml`; a preset name or a
            file path; or a mapping of fields (validated the same way).

    Raises:
        ConfigError: naming the file (or "<name> controller config"), the field and the reason.
    """
    model, _ = _entry(name)
    return load_component_config(model, config, kind="controllers", name=name, field="controller")


def make_controller(
    name: str, params: VehicleParams, config: str | Path | Mapping[str, Any] | None = None
) -> Controller:
    """A controller `name` (see `available_controllers`) for the vehicles `params`.

    Args:
        name: "rpt" (the default in configs), "pd", "geometric" or "bounded".
        params: the vehicles, one row per agent (or one row for identical agents).
        config: see `load_controller_config`.
    """
    _, controller_type = _entry(name)
    return controller_type(params, load_controller_config(name, config))
