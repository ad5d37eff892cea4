"""PX4 ULog import: the four real logs convert; a synthetic log with a known trajectory round-trips."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.cli import main
from gcs.flightlog import read_flight_log
from gcs.geometry import euler_from_quat
from gcs.recording.ulog_import import UlogImportError, import_ulog
from gcs.types import GRAVITY_M_S2
from tests.conftest import SHARED_DATA

pytestmark = pytest.mark.unit

ULOG_DIR = SHARED_DATA / "ulog"
REAL_LOGS = sorted(ULOG_DIR.glob("*.ulg"))
MASS_KG = 1.5


def test_the_real_logs_are_there():
    assert len(REAL_LOGS) == 4, f"expected the four PX4 sample logs in {ULOG_DIR}"


@pytest.mark.parametrize("path", REAL_LOGS, ids=lambda p: p.name)
def test_real_px4_logs_convert_and_read_back(tmp_path, path):
    result = import_ulog(path, mass_kg=MASS_KG)
    out = tmp_path / "flight.csv"
    assert main(["import-ulog", str(path), "--csv", str(out), "--mass", str(MASS_KG)]) == 0
    log = read_flight_log(out)
    assert len(log) == len(result.log) > 100
    np.testing.assert_allclose(log.position, result.log.position)
    np.testing.assert_allclose(np.linalg.norm(log.quaternion, axis=1), 1.0, atol=1e-9)
    assert log.meta["mass"] == MASS_KG
    assert any(note.startswith("thrust from") for note in result.notes)


def test_sitl_takeoff_log_climbs_and_thrust_is_near_weight_in_air():
    result = import_ulog(ULOG_DIR / "sample_px4_events.ulg", mass_kg=MASS_KG)
    log = result.log
    assert log.meta["thrust_source"] == "vehicle_thrust_setpoint.xyz[2]"
    assert log.position[:, 2].max() > 1.5  # ENU up: the SITL vehicle climbs to ~2 m
    airborne = (log.position[:, 2] > 1.0) & (np.linalg.norm(log.velocity, axis=1) < 1.0)
    assert airborne.sum() > 15
    # With the logged hover-thrust estimate, thrust while hovering is the weight.
    assert np.median(log.thrust[airborne]) == pytest.approx(MASS_KG * GRAVITY_M_S2, rel=0.1)


def test_field_names_of_older_px4_versions():
    old = import_ulog(ULOG_DIR / "sample.ulg", mass_kg=MASS_KG)
    assert old.log.meta["thrust_source"] == "vehicle_attitude_setpoint.thrust"
    middle = import_ulog(ULOG_DIR / "sample_log_small.ulg", mass_kg=MASS_KG)
    assert middle.log.meta["thrust_source"] == "vehicle_attitude_setpoint.thrust_body[2]"
    assert middle.log.body_rates is not None


def _synthetic_ulog(path, t_s, north, east, down, roll, pitch, yaw_ned, thrust_normalised, hover):
    """`hover` is what the log's hover_thrust_estimate says: a number, or an array (T,) of a time-varying estimate."""
    # Take a real SITL log's definitions and replace its data with a known trajectory (pyulog writes it).
    from pyulog import ULog

    ulog = ULog(str(ULOG_DIR / "sample_px4_events.ulg"))
    t_us = (1_000_000 + t_s * 1e6).astype(np.uint64)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw_ned / 2), np.sin(yaw_ned / 2)
    q_ned = np.stack(  # ZYX Euler (FRD body in NED), written out independently of gcs.geometry
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=1,
    )
    keep = {"vehicle_local_position", "vehicle_attitude", "vehicle_thrust_setpoint", "hover_thrust_estimate"}
    ulog._data_list = [d for d in ulog.data_list if d.name in keep and d.multi_id == 0]
    for data_set in ulog.data_list:
        new = {}
        for name, column in data_set.data.items():
            new[name] = np.zeros(len(t_us), dtype=column.dtype)
        new["timestamp"] = t_us
        if data_set.name == "vehicle_local_position":
            new.update(x=north, y=east, z=down)
            velocity = [np.gradient(v, t_s) for v in (north, east, down)]
            new.update(vx=velocity[0], vy=velocity[1], vz=velocity[2])
        elif data_set.name == "vehicle_attitude":
            for i in range(4):
                new[f"q[{i}]"] = q_ned[:, i]
        elif data_set.name == "vehicle_thrust_setpoint":
            new["xyz[2]"] = -thrust_normalised
        else:
            new["hover_thrust"] = np.broadcast_to(hover, t_us.shape)
            new["valid"] = np.ones(len(t_us), dtype=new["valid"].dtype)
        data_set.data = {name: np.asarray(values).astype(data_set.data[name].dtype) for name, values in new.items()}
    ulog.write_ulog(str(path))


def test_synthetic_ulog_with_known_trajectory(tmp_path):
    t = np.arange(0.0, 10.0, 0.02)
    north, east, down = np.cos(t), 2.0 * np.sin(t), -(1.0 + 0.1 * t)
    roll, pitch, yaw_ned = 0.1 * np.sin(t), 0.05 * np.cos(t), 0.3 * t - 1.0
    thrust = 0.45 * (1.0 + 0.1 * np.sin(2 * t))
    path = tmp_path / "synthetic.ulg"
    _synthetic_ulog(path, t, north, east, down, roll, pitch, yaw_ned, thrust, hover=0.45)

    log = import_ulog(path, mass_kg=0.8).log
    assert len(log) == len(t)
    # The flight never hovers, so the constant calibration is the MPC_THR_HOVER setting (0.5 in the template
    # log), never PX4's hover_thrust_estimate (0.45 here).
    assert log.meta["thrust_calibration"]["method"] == "parameter MPC_THR_HOVER"
    np.testing.assert_allclose(log.t, t - t[0], atol=1e-6)
    # ENU = (east, north, up).
    np.testing.assert_allclose(log.position, np.stack([east, north, -down], axis=1), atol=1e-5)
    euler = euler_from_quat(log.quaternion)
    # FLU roll equals FRD roll; FLU pitch is minus FRD pitch (y axis flipped); yaw_enu = pi/2 - yaw_ned.
    np.testing.assert_allclose(euler[:, 0], roll, atol=1e-5)
    np.testing.assert_allclose(euler[:, 1], -pitch, atol=1e-5)
    wrapped = np.angle(np.exp(1j * (euler[:, 2] - (np.pi / 2 - yaw_ned))))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-5)
    np.testing.assert_allclose(log.thrust, thrust / 0.5 * 0.8 * GRAVITY_M_S2, rtol=1e-5)


def test_thrust_calibration_is_the_steady_hover_of_the_flight_not_the_adapting_estimate(tmp_path):
    """A 6 s hover at thrust 0.42, then a climb; PX4's estimate drifts from 0.35 to 0.55 (it adapts to the very
    thrust-scale and battery effects the gap tool looks for): the calibration is the one constant 0.42."""
    t = np.arange(0.0, 12.0, 0.02)
    climbing = t > 6.0
    down = -1.0 - np.where(climbing, 0.5 * (t - 6.0) ** 2 / 6.0, 0.0)
    zero = np.zeros_like(t)
    hover_thrust = 0.42
    thrust = hover_thrust * np.where(climbing, 1.1, 1.0)
    path = tmp_path / "hover.ulg"
    _synthetic_ulog(path, t, zero, zero, down, zero, zero, zero, thrust, hover=np.linspace(0.35, 0.55, t.size))
    result = import_ulog(path, mass_kg=1.2)
    calibration = result.log.meta["thrust_calibration"]
    assert calibration["method"] == "steady_hover"
    assert calibration["hover_thrust"] == pytest.approx(hover_thrust, rel=1e-3)
    assert calibration["absorbs"] == ["thrust_scale"]  # the gap tool reports thrust_scale as unobservable
    assert calibration["px4_hover_thrust_estimate_range"] == pytest.approx([0.35, 0.55], abs=1e-6)
    np.testing.assert_allclose(result.log.thrust, thrust / hover_thrust * 1.2 * GRAVITY_M_S2, rtol=1e-3)
    given = import_ulog(path, mass_kg=1.2, hover_thrust=0.4).log.meta["thrust_calibration"]
    assert (given["method"], given["hover_thrust"], given["absorbs"]) == ("given", 0.4, [])


def test_not_a_ulog_is_rejected(tmp_path):
    bogus = tmp_path / "bogus.ulg"
    bogus.write_bytes(b"this is not a ulog file at all")
    with pytest.raises(UlogImportError, match=r"bogus\.ulg"):
        import_ulog(bogus, mass_kg=1.0)


def test_mass_is_required_positive():
    with pytest.raises(UlogImportError, match="mass"):
        import_ulog(REAL_LOGS[0], mass_kg=0.0)
