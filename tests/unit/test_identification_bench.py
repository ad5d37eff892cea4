"""Bench fitting (issue #8): constants recovered from synthetic thrust-stand data; bad files rejected with a reason."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.identification.bench import fit_bench
from gcs.identification.bench_data import BenchData, BenchDataError, check_bench_data, read_bench_csv, write_bench_csv
from gcs.identification.pendulum import bifilar_inertia, bifilar_period, read_pendulum_csv
from gcs.identification.synthetic_bench import MADE_UP_MOTOR, NUSWARM_MOTOR, MotorTruth, synthetic_bench
from gcs.vehicle import load_vehicle

pytestmark = pytest.mark.unit

RECOVERY_TOLERANCE = 0.02
"""Issue #8: k_t and k_m within 2%."""
LIMITS_A = {"nuswarm": 5.0, "made_up": 12.0}
MOTORS = {"nuswarm": NUSWARM_MOTOR, "made_up": MADE_UP_MOTOR}


def _fit(truth: MotorTruth, seed: int, **kwargs):
    limit = LIMITS_A["nuswarm" if truth is NUSWARM_MOTOR else "made_up"]
    return fit_bench(check_bench_data(synthetic_bench(truth, np.random.default_rng(seed), **kwargs)),
                     current_limit_a=limit)


@pytest.mark.parametrize("motor", list(MOTORS))
@pytest.mark.parametrize("with_time", [True, False])
def test_recovers_rotor_constants(motor, with_time):
    truth = MOTORS[motor]
    for seed in range(3):
        fit = _fit(truth, seed, with_time=with_time, thrust_noise_fraction=0.02)
        assert fit.motor_constant.value == pytest.approx(truth.motor_constant, rel=RECOVERY_TOLERANCE)
        assert fit.moment_constant.value == pytest.approx(truth.moment_constant_m, rel=RECOVERY_TOLERANCE)
        # The reported uncertainty is honest: the truth lies within 4 standard errors.
        assert abs(fit.motor_constant.value - truth.motor_constant) < 4 * fit.motor_constant.standard_error
        assert fit.motor_constant.r_squared > 0.99
        assert fit.current is not None
        expected = truth.speed_at_current(LIMITS_A[motor])
        assert fit.current.max_speed_rad_s == pytest.approx(expected, rel=0.01)
        assert not fit.current.extrapolated


def test_nuswarm_speed_limit_is_gestelts_2700_rad_s_at_5_a():
    fit = _fit(NUSWARM_MOTOR, 11, with_time=False)
    assert fit.current is not None
    assert fit.current.max_speed_rad_s == pytest.approx(2700.0, rel=0.01)


@pytest.mark.parametrize("motor", list(MOTORS))
def test_step_tests_recover_time_constants(motor):
    truth = MOTORS[motor]
    fit = _fit(truth, 5)
    assert fit.steps is not None
    assert fit.steps.tau_up_s == pytest.approx(truth.time_constant_up_s, rel=0.1)
    assert fit.steps.tau_down_s == pytest.approx(truth.time_constant_down_s, rel=0.1)


def test_static_only_data_has_no_time_constants():
    assert _fit(NUSWARM_MOTOR, 0, with_time=False).steps is None


def _good(tmp_path, **changes) -> BenchData:
    data = synthetic_bench(NUSWARM_MOTOR, np.random.default_rng(2), with_time=False)
    return dataclasses.replace(data, **changes)


def _rejected(tmp_path, data: BenchData) -> str:
    path = write_bench_csv(tmp_path / "bench.csv", data)
    with pytest.raises(BenchDataError) as error:
        read_bench_csv(path)
    assert str(path) in str(error.value)
    return str(error.value)


def test_rejects_too_few_points(tmp_path):
    data = _good(tmp_path)
    short = dataclasses.replace(data, speed_rad_s=data.speed_rad_s[:5], thrust_n=data.thrust_n[:5],
                                torque_n_m=data.torque_n_m[:5], current_a=data.current_a[:5])
    assert "at least 8" in _rejected(tmp_path, short)


def test_rejects_thrust_not_increasing_with_speed(tmp_path):
    data = _good(tmp_path)
    shuffled = np.random.default_rng(0).permutation(data.thrust_n)
    message = _rejected(tmp_path, dataclasses.replace(data, thrust_n=shuffled))
    assert "'thrust_n' does not increase" in message


def test_rejects_speed_in_rpm(tmp_path):
    data = _good(tmp_path)
    message = _rejected(tmp_path, dataclasses.replace(data, speed_rad_s=data.speed_rad_s * 60 / (2 * np.pi)))
    assert "'speed_rad_s'" in message and "RPM" in message


def test_rejects_thrust_in_grams(tmp_path):
    data = _good(tmp_path)
    message = _rejected(tmp_path, dataclasses.replace(data, thrust_n=data.thrust_n / 9.80665e-3))
    assert "thrust_n" in message and "grams" in message


def test_rejects_torque_in_newton_millimetres(tmp_path):
    data = _good(tmp_path)
    message = _rejected(tmp_path, dataclasses.replace(data, torque_n_m=data.torque_n_m * 1000))
    assert "'torque_n_m'" in message and "N mm" in message


def test_rejects_nan(tmp_path):
    data = _good(tmp_path)
    torque = data.torque_n_m.copy()
    torque[7] = np.nan
    message = _rejected(tmp_path, dataclasses.replace(data, torque_n_m=torque))
    assert "'torque_n_m'" in message and "NaN" in message


def test_rejects_missing_column(tmp_path):
    path = tmp_path / "bench.csv"
    path.write_text("speed_rad_s,thrust_n\n100,0.01\n")
    with pytest.raises(BenchDataError, match=r"missing column.*torque_n_m"):
        read_bench_csv(path)


def test_rejects_rpm_column_with_conversion_hint(tmp_path):
    path = tmp_path / "bench.csv"
    path.write_text("rpm,thrust_n,torque_n_m\n10000,0.3,0.005\n")
    with pytest.raises(BenchDataError, match="RPM x 2 pi / 60"):
        read_bench_csv(path)


def test_rejects_non_number(tmp_path):
    path = tmp_path / "bench.csv"
    path.write_text("speed_rad_s,thrust_n,torque_n_m\n100,abc,0.001\n")
    with pytest.raises(BenchDataError, match="line 2, column 'thrust_n': not a number"):
        read_bench_csv(path)


def test_bifilar_formula_round_trip():
    period = bifilar_period(0.195, 3.9195e-4, 1.0, 0.12)
    assert bifilar_inertia(0.195, period, 1.0, 0.12) == pytest.approx(3.9195e-4)


def test_pendulum_file(tmp_path):
    truth = (3.9195e-4, 4.0515e-4, 6.3890e-4)
    rng = np.random.default_rng(0)
    lines = ["axis,period_s,wire_length_m,wire_separation_m,mass_kg"]
    for axis, inertia in zip("xyz", truth, strict=True):
        for _ in range(3):
            period = bifilar_period(0.195, inertia, 0.8, 0.10) * (1 + rng.normal(0, 0.003))
            lines.append(f"{axis},{period},0.8,0.10,0.195")
    path = tmp_path / "pendulum.csv"
    path.write_text("\n".join(lines) + "\n")
    estimate = read_pendulum_csv(path)
    assert np.allclose(estimate.inertia_kg_m2, truth, rtol=0.02)
    assert estimate.counts == (3, 3, 3)


def test_cli_from_bench_writes_a_loadable_config_plot_and_sidecar(tmp_path, capsys):
    bench = write_bench_csv(tmp_path / "bench.csv", synthetic_bench(NUSWARM_MOTOR, np.random.default_rng(4)))
    out, plot = tmp_path / "nuswarm_bench.yaml", tmp_path / "fit.png"
    code = main(["vehicle", "from-bench", str(bench), "--base", "nuswarm", "--mass", "0.2",
                 "--inertia", "3.9e-4,4.0e-4,6.4e-4", "--out", str(out), "--plot", str(plot)])
    assert code == 0
    vehicle = load_vehicle(out)
    assert vehicle.name == "nuswarm_bench"
    assert vehicle.rotor.motor_constant == pytest.approx(NUSWARM_MOTOR.motor_constant, rel=0.02)
    assert vehicle.rotor.max_rot_velocity_rad_s == pytest.approx(2700, rel=0.01)
    assert vehicle.mass_kg == 0.2
    assert "rotor.time_constant_up_s" not in vehicle.assumed
    assert "R^2" in out.read_text().split("name:")[0]  # fit quality as comments
    summary = json.loads(out.with_suffix(".fit.json").read_text())
    assert summary["motor_constant"]["standard_error"] > 0
    assert plot.stat().st_size > 10_000
    assert "k_t =" in capsys.readouterr().out
    from gcs.sim_agents import Simulator

    Simulator(vehicle)  # the simulator loads it


def test_cli_from_bench_without_base_needs_geometry(tmp_path, capsys):
    bench = write_bench_csv(tmp_path / "bench.csv", synthetic_bench(MADE_UP_MOTOR, np.random.default_rng(4),
                                                                    with_time=False))
    out = tmp_path / "big.yaml"
    assert main(["vehicle", "from-bench", str(bench), "--out", str(out), "--current-limit", "12"]) == 2
    assert "--mass" in capsys.readouterr().err
    code = main(["vehicle", "from-bench", str(bench), "--out", str(out), "--current-limit", "12", "--mass", "1.2",
                 "--inertia", "0.01,0.01,0.018", "--arm-length", "0.2", "--rotor-radius", "0.1"])
    assert code == 0
    vehicle = load_vehicle(out)
    assert "rotor.time_constant_up_s" in vehicle.assumed
    assert vehicle.rotor.max_rot_velocity_rad_s == pytest.approx(MADE_UP_MOTOR.speed_at_current(12.0), rel=0.01)
