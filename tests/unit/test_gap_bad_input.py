"""Bad flight logs give a clear error naming the file and the column (issue #7)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.flightlog import FlightLog, FlightLogError, UnanalysableFlightError, write_flight_log
from gcs.geometry import attitude_from_acceleration, rotation_to_quat
from gcs.sim2real.checks import check_flight
from gcs.sim2real.data import prepare_flight
from gcs.sim2real.diagnose import NoAnalysableFlightError, diagnose
from gcs.sim2real.inputs import load_flight_logs
from gcs.types import GRAVITY_M_S2

pytestmark = pytest.mark.unit
MASS = 0.195


def _flight(rng: np.random.Generator, samples: int = 1500) -> FlightLog:
    """A sway with thrust and attitude from the flatness map, so the nominal model explains it."""
    t = np.arange(samples) * 0.01
    position = np.stack([np.sin(t), 0.6 * np.cos(0.8 * t), 1.0 + 0.1 * np.sin(0.7 * t)], axis=1)
    acceleration = np.stack([-np.sin(t), -0.6 * 0.64 * np.cos(0.8 * t), -0.049 * np.sin(0.7 * t)], axis=1)
    specific_thrust, R = attitude_from_acceleration(acceleration, np.full(samples, 0.4))
    quaternion = rotation_to_quat(R)
    thrust = MASS * specific_thrust
    position += rng.normal(0, 1e-3, position.shape)
    return FlightLog(t=t, position=position, quaternion=quaternion, thrust=thrust, meta={"mass": MASS}, source="f.csv")


def _replace(log: FlightLog, **changes) -> FlightLog:
    fields = {k: getattr(log, k) for k in ("t", "position", "quaternion", "thrust", "meta", "source")}
    fields.update(changes)
    return FlightLog(**fields)


def test_good_flight_prepares(rng):
    data = prepare_flight(_flight(rng))
    assert data.index.size > 100
    assert data.noise_position_m == pytest.approx(1e-3, rel=0.2)


def test_positions_in_millimetres(rng):
    log = _flight(rng)
    with pytest.raises(FlightLogError, match=r"f\.csv.*'px,py,pz'.*millimetres"):
        prepare_flight(_replace(log, position=log.position * 1000.0))


def test_thrust_far_from_weight_in_hover(rng):
    log = _flight(rng)
    with pytest.raises(FlightLogError, match=r"f\.csv.*column 'thrust'.*m g in hover"):
        prepare_flight(_replace(log, thrust=log.thrust / (MASS * GRAVITY_M_S2) * 0.5))  # normalised by mistake
    with pytest.raises(FlightLogError, match=r"column 'thrust'"):
        prepare_flight(_replace(log, thrust=log.thrust * 1000 / GRAVITY_M_S2))  # grams-force by mistake


def test_quaternion_in_xyzw_order(rng):
    log = _flight(rng)
    with pytest.raises(FlightLogError, match=r"f\.csv: columns 'qw,qx,qy,qz' read as x, y, z, w order explain"):
        check_flight(prepare_flight(_replace(log, quaternion=np.roll(log.quaternion, -1, axis=1))))
    flight = check_flight(prepare_flight(log))  # the documented reading is kept and the comparison reported
    assert flight.checks["attitude_convention"]["used"].startswith("w, x, y, z")


def test_not_flying(rng):
    log = _flight(rng)
    grounded = log.position.copy()
    grounded[:, 2] = 0.0
    with pytest.raises(UnanalysableFlightError, match=r"column 'pz'"):
        prepare_flight(_replace(log, position=grounded))


def test_converted_thrust_that_does_not_carry_the_vehicle_is_unanalysable_not_a_unit_mistake(rng):
    log = _flight(rng)
    weak = _replace(log, thrust=log.thrust * 0.2, meta={"mass": MASS, "converter": "gcs import-ulog"})
    with pytest.raises(UnanalysableFlightError, match=r"f\.csv: the thrust converted by gcs import-ulog is 0\.20 x"):
        prepare_flight(weak)


def test_unanalysable_logs_are_reported_beside_the_diagnosis_and_alone_give_an_empty_result(rng):
    good, other = _flight(rng), _flight(rng)
    grounded = _replace(good, position=good.position * np.array([1.0, 1.0, 0.0]), source="ground.csv")
    result = diagnose([[good]], [[other], [grounded]], candidates=["wind"])
    assert [(u.source, u.role) for u in result.unanalysed] == [("ground.csv", "holdout")]
    assert result.to_json()["unanalysed"][0]["reason"].startswith("ground.csv: column 'pz'")
    with pytest.raises(NoAnalysableFlightError, match=r"no analysable holdout flight: ground\.csv") as nothing:
        diagnose([[good]], [[grounded]], candidates=["wind"])
    document = nothing.value.to_json()
    assert document["selected"] == [] and document["gap"] is None and len(document["unanalysed"]) == 1


def _unnormalised(line: str) -> str:
    values = line.split(",")
    return ",".join(values[:4] + ["0.6"] * 4 + values[8:])


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda lines: [lines[0].replace("thrust", "force"), *lines[1:]], r"missing column\(s\) thrust"),
        (lambda lines: [*lines[:5], lines[7], *lines[5:]], r"column 't' is not strictly increasing"),
        (lambda lines: [*lines[:3], lines[3].replace(lines[3].split(",")[1], "nan", 1), *lines[4:]], r"'px'.*NaN"),
        (lambda lines: [*lines[:3], _unnormalised(lines[3]), *lines[4:]],
         r"'qw,qx,qy,qz' are not a unit quaternion"),
    ],
    ids=["missing-column", "non-monotonic-time", "nan", "quaternion-not-normalised"],
)
def test_csv_errors_name_file_and_column(rng, tmp_path, edit, message):
    path = write_flight_log(tmp_path / "flight.csv", _flight(rng))
    lines = path.read_text().splitlines()
    path.write_text("\n".join(edit(lines)) + "\n")
    with pytest.raises(FlightLogError, match=message) as error:
        load_flight_logs([path])
    assert "flight.csv" in str(error.value)


def test_cli_reports_the_error_and_ulog_hook(rng, tmp_path, capsys):
    good = write_flight_log(tmp_path / "good.csv", _flight(rng))
    ulog = tmp_path / "flight.ulg"
    ulog.write_bytes(b"ULog")
    assert main(["gap", "diagnose", str(good), "--holdout", str(ulog)]) == 2
    assert "flight.ulg" in capsys.readouterr().err
    (tmp_path / "mm.json").write_text(json.dumps({"mass": MASS}))
    log = _flight(rng)
    mm = write_flight_log(tmp_path / "mm.csv", _replace(log, position=log.position * 1000.0))
    assert main(["gap", "diagnose", str(good), "--holdout", str(mm)]) == 2
    assert "mm.csv" in capsys.readouterr().err
