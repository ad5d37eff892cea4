"""Every controller closing the loop around the simulated NUSwarm (500 Hz physics, 50 Hz control)."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys

import numpy as np
import pytest

from gcs.control import available_controllers, load_controller_config, make_controller
from gcs.control.references import Hover
from gcs.headless.loop import fly
from gcs.sim_agents import Simulator
from gcs.types import QuadState
from gcs.vehicle import EffectsConfig, VehicleConfig, WindEffect, load_vehicle
from tests.conftest import REPO_ROOT

pytestmark = pytest.mark.unit

CONTROL_RATE_HZ = 50.0
HOVER_POINT_M = np.array([0.0, 0.0, 1.0])
CONVERGED_M = 0.02
WIND_ACCELERATION_M_S2 = 1.0


def _hovering(vehicle: VehicleConfig, position: np.ndarray) -> QuadState:
    state = QuadState.at_rest(np.atleast_2d(position))
    return dataclasses.replace(state, rotor_speeds=np.full((1, 4), vehicle.hover_rotor_speed_rad_s))


def _hold(vehicle: VehicleConfig, controller: str, start: np.ndarray, duration_s: float, config=None) -> np.ndarray:
    """Position errors [m] (T,) of one vehicle told to hold HOVER_POINT_M."""
    simulator = Simulator(vehicle, 1, initial_state=_hovering(vehicle, start))
    tracker = make_controller(controller, simulator.params, config)
    reference = Hover(position=HOVER_POINT_M).for_agents(position_offsets=np.zeros((1, 3)))
    record = fly(simulator, tracker, reference.sample, duration_s, control_rate_hz=CONTROL_RATE_HZ)
    return record.position_error()[:, 0]


@pytest.mark.parametrize("controller", available_controllers())
def test_converges_from_a_one_metre_offset(controller):
    errors = _hold(load_vehicle("nuswarm"), controller, HOVER_POINT_M + np.array([1.0, 0.0, 0.0]), 5.0)
    assert errors[0] == pytest.approx(1.0)
    assert errors[-1] < CONVERGED_M
    assert np.all(np.isfinite(errors))


def test_converges_from_a_diagonal_offset_with_yaw():
    vehicle = load_vehicle("nuswarm")
    simulator = Simulator(vehicle, 1, initial_state=_hovering(vehicle, HOVER_POINT_M + np.array([-0.5, 0.6, -0.4])))
    tracker = make_controller("rpt", simulator.params)
    reference = Hover(position=HOVER_POINT_M, yaw_rad=1.0).for_agents(position_offsets=np.zeros((1, 3)))
    record = fly(simulator, tracker, reference.sample, 5.0, control_rate_hz=CONTROL_RATE_HZ)
    assert record.position_error()[-1, 0] < CONVERGED_M


def test_rpt_integral_removes_a_constant_disturbance():
    windy = load_vehicle("nuswarm").with_effects(EffectsConfig(wind=WindEffect(ax=WIND_ACCELERATION_M_S2)))
    gains = load_controller_config("rpt").model_dump()
    without = {**gains, "xy": {**gains["xy"], "k_i": 0.0}, "z": {**gains["z"], "k_i": 0.0}}
    steady_with = np.mean(_hold(windy, "rpt", HOVER_POINT_M, 6.0)[-50:])
    steady_without = np.mean(_hold(windy, "rpt", HOVER_POINT_M, 6.0, without)[-50:])
    # Without the integral the error settles at a / F_P; F_P = omega_n^2 / eps^2 = 25 1/s^2 here.
    assert steady_without == pytest.approx(WIND_ACCELERATION_M_S2 / 25.0, rel=0.2)
    assert steady_with < 0.05 * steady_without


def _tracking_benchmark():
    path = REPO_ROOT / "benchmarks" / "tracking.py"
    spec = importlib.util.spec_from_file_location("tracking_benchmark", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses need the module registered
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_rpt_with_drag_compensation_beats_the_gestelt_figure_on_the_circle():
    benchmark = _tracking_benchmark()
    compensated = benchmark.track_circle("rpt", laps=2)
    uncompensated = benchmark.track_circle("rpt", {"drag_compensation": False}, laps=2)
    assert compensated.max_error_m <= benchmark.PAPER_MAX_ERROR_M
    assert compensated.max_error_m < 0.8 * uncompensated.max_error_m
