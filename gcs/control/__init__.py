"""Trajectory-tracking controllers (DESIGN §3): RPT (default), PD, geometric SE(3), bounded.

Each law is a pure function over (N, ...) arrays; a thin `Controller` object per law holds
the gains and the integrator state and exposes `compute(state, reference, dt) ->
AttitudeTarget` and `reset(mask)`. Build one by name with `make_controller(name, params,
config)`, gains from `configs/controllers/<name>.yaml`.
"""

from gcs.control.base import (
    Controller,
    ControllerConfig,
    attitude_target_from_acceleration,
    body_rates_from_jerk,
    broadcast_reference,
    limit_tilt,
)
from gcs.control.bounded import BoundedConfig, BoundedController, bounded_acceleration
from gcs.control.geometric import GeometricConfig, GeometricController, geometric_control, scaled_gains
from gcs.control.pd import PdConfig, PdController, pd_acceleration, pd_roll_pitch
from gcs.control.registry import DEFAULT_CONTROLLER, available_controllers, load_controller_config, make_controller
from gcs.control.rpt import (
    RptAxisGains,
    RptConfig,
    RptController,
    RptGains,
    hover_drag_coefficients,
    rpt_acceleration,
    rpt_axis_gains,
    rpt_gains,
)

__all__ = [
    "DEFAULT_CONTROLLER",
    "BoundedConfig",
    "BoundedController",
    "Controller",
    "ControllerConfig",
    "GeometricConfig",
    "GeometricController",
    "PdConfig",
    "PdController",
    "RptAxisGains",
    "RptConfig",
    "RptController",
    "RptGains",
    "attitude_target_from_acceleration",
    "available_controllers",
    "body_rates_from_jerk",
    "bounded_acceleration",
    "broadcast_reference",
    "geometric_control",
    "hover_drag_coefficients",
    "limit_tilt",
    "load_controller_config",
    "make_controller",
    "pd_acceleration",
    "pd_roll_pitch",
    "rpt_acceleration",
    "rpt_axis_gains",
    "rpt_gains",
    "scaled_gains",
]
