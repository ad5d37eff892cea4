"""Controllers by name, configured from `configs/controllers/<name>.yaml` (STYLE 4, 8)."""

from __future__ import annotations

from gcs.control.base import Controller, ControllerConfig
from gcs.control.bounded import BoundedConfig, BoundedController
from gcs.control.geometric import GeometricConfig, GeometricController
from gcs.control.pd import PdConfig, PdController
from gcs.control.rpt import RptConfig, RptController
from gcs.registry import ConfigSource, Registry
from gcs.vehicle import VehicleParams

DEFAULT_CONTROLLER = "rpt"

CONTROLLERS: Registry[ControllerConfig, type[Controller]] = Registry(
    kind="controllers",
    field="controller",
    default=DEFAULT_CONTROLLER,
    entries={
        "rpt": (RptConfig, RptController),
        "pd": (PdConfig, PdController),
        "geometric": (GeometricConfig, GeometricController),
        "bounded": (BoundedConfig, BoundedController),
    },
)


def available_controllers() -> list[str]:
    """Names accepted by `make_controller`, the default first."""
    return CONTROLLERS.available()


def load_controller_config(name: str, config: ConfigSource = None) -> ControllerConfig:
    """The validated gains of controller `name`.

    Args:
        name: a registered controller.
        config: None for the shipped `configs/controllers/<name>.yaml`; a preset name or a
            file path; or a mapping of fields (validated the same way).

    Raises:
        ConfigError: naming the file (or "<name> controller config"), the field and the reason.
    """
    return CONTROLLERS.load_config(name, config)


def make_controller(name: str, params: VehicleParams, config: ConfigSource = None) -> Controller:
    """A controller `name` (see `available_controllers`) for the vehicles `params`.

    Args:
        name: "rpt" (the default in configs), "pd", "geometric" or "bounded".
        params: the vehicles, one row per agent (or one row for identical agents).
        config: see `load_controller_config`.
    """
    controller_type = CONTROLLERS.factory(name)
    return controller_type(params, load_controller_config(name, config))
