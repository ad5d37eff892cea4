"""The gap tool on the real PX4 logs of ../shared/data/ulog: a diagnosis where the log holds a flight,
an empty result with a reason naming the file where it does not (a result, not an error)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs.cli import main
from tests.conftest import SHARED_DATA

pytestmark = pytest.mark.integration

ULOGS = SHARED_DATA / "ulog"
MASS_KG = 1.5


def test_sitl_flight_log_is_diagnosed(tmp_path):
    log = ULOGS / "sample_px4_events.ulg"
    out = tmp_path / "gap.json"
    assert main(["gap", "diagnose", str(log), "--holdout", str(log), "--mass", str(MASS_KG), "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    assert document["gap"]["holdout"]["before"] > 0
    assert document["localization"], "the residual is located (axis, height, time statements)"
    assert {"selected", "candidates", "gap", "localization"} <= set(document)


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("sample.ulg", "motors_off"),  # bench log, never flown: no thrust, whatever the land detector says
        ("sample_logging_tagged_and_default_params.ulg", "motors_off"),  # armed on the ground, never took off
        ("sample_log_small.ulg", "multicopter thrust model does not describe"),  # VTOL: thrust 0.18 x what it needs
    ],
)
def test_logs_without_an_analysable_flight_give_an_empty_result_with_the_reason(tmp_path, capsys, name, reason):
    log = ULOGS / name
    out, report = tmp_path / "gap.json", tmp_path / "gap.html"
    argv = ["gap", "diagnose", str(log), "--holdout", str(log), "--mass", str(MASS_KG), "--json", str(out)]
    assert main([*argv, "--report", str(report)]) == 0
    document = json.loads(out.read_text())
    assert document["selected"] == [] and document["candidates"] == [] and document["gap"] is None
    assert document["conclusion"].startswith("no analysable")
    [entry] = document["unanalysed"]
    assert entry["source"] == str(log) and reason in entry["reason"]
    assert reason in capsys.readouterr().out
    assert reason in report.read_text()


def test_an_unanalysable_log_beside_a_flight_is_reported_and_the_flight_diagnosed(tmp_path):
    flight, bench = ULOGS / "sample_px4_events.ulg", ULOGS / "sample.ulg"
    out = tmp_path / "gap.json"
    argv = ["gap", "diagnose", str(flight), "--holdout", str(flight), str(bench), "--mass", str(MASS_KG)]
    assert main([*argv, "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    assert document["gap"]["holdout"]["before"] > 0
    assert [(u["source"], u["role"]) for u in document["unanalysed"]] == [(str(bench), "holdout")]
    assert "not analysable" in document["conclusion"]


def test_ulog_without_mass_is_refused(capsys):
    log = ULOGS / "sample_px4_events.ulg"
    assert main(["gap", "diagnose", str(log), "--holdout", str(log)]) == 2
    assert "give --mass" in capsys.readouterr().err


# Real flights of other vehicles and labs (issue 14): ../shared/data/crazyflie and ../shared/data/px4-sih.

CRAZYFLIE = SHARED_DATA / "crazyflie"
PX4_SIH = SHARED_DATA / "px4-sih"
SIH_MASS_KG = 1.0  # SIH_MASS of the simulated vehicle


def _truth(folder):
    return json.loads((folder / "truth.json").read_text())


def test_px4_sih_drag_from_raw_ulogs_with_takeoff_and_landing(tmp_path):
    """d = SIH_KDV / SIH_MASS = 0.3 1/s, fit on the circles and held out on the lemniscate, from the raw ULogs."""
    truth = _truth(PX4_SIH)["files"]
    expected = truth["circle_1_kdv0.3.ulg"]["expected_linear_drag_d_per_s"]
    fit = [str(PX4_SIH / f"circle_{v}_kdv0.3.ulg") for v in (1, 2, 3)]
    out = tmp_path / "gap.json"
    hold = str(PX4_SIH / "lemniscate_2.5_kdv0.3.ulg")
    argv = ["gap", "diagnose", *fit, "--holdout", hold, "--mass", str(SIH_MASS_KG)]
    assert main([*argv, "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    selected = {e["effect"]: e for e in document["selected"]}
    drag = selected["rotor_drag"]
    for axis in ("dx", "dy"):
        assert drag["params"][axis] == pytest.approx(expected, rel=0.2)
        assert drag["intervals"][axis][0] <= expected <= drag["intervals"][axis][1]
    assert "wind" not in selected and "thrust_scale" not in selected  # the take-off and landing did not poison it
    status = {o["effect"]: o for o in document["observability"]}
    assert status["thrust_scale"]["status"] == "unobservable"  # the constant hover calibration absorbs it
    for record in document["files"]:
        assert record["thrust_calibration"]["method"] == "steady_hover"
        name = Path(record["source"]).name
        segments = truth[name]["segments_boot_us"]
        rules = {e["rule"]: e for e in record["exclusions"]}
        assert {"ground_contact", "takeoff_landing_transient"} <= set(rules)
        # The touchdown (simulator truth), seconds before PX4's land detector saw it, is left out.
        touchdown_s = (segments["touchdown_truth"] - record_start_us(record)) * 1e-6
        spans = [s for e in rules.values() for s in e["spans_s"]]
        assert any(start <= touchdown_s + 0.3 and touchdown_s + 0.3 <= end for start, end in spans)


def record_start_us(record) -> int:
    from pyulog import ULog

    local = ULog(record["source"], ["vehicle_local_position"]).get_dataset("vehicle_local_position")
    return int(local.data["timestamp"][0])


@pytest.mark.parametrize("name", ["log09", "log24"])
def test_crazyflie_upgraded_propellers_give_their_thrust_scale(name):
    """Fit the first half of a flight, hold out the second: k within 10 % of truth.json's least-squares k."""
    from gcs.flightlog import read_flight_log
    from gcs.sim2real.diagnose import diagnose
    from gcs.sim2real.inputs import split_halves

    truth = _truth(CRAZYFLIE)[f"{name}.csv"]
    assert truth["suggested_use"] == "thrust_scale"
    first, second = split_halves(read_flight_log(CRAZYFLIE / f"{name}.csv"))
    document = diagnose([[first]], [[second]]).to_json()
    selected = {e["effect"]: e for e in document["selected"]}
    assert selected["thrust_scale"]["params"]["k"] == pytest.approx(truth["k"], rel=0.1)


def test_crazyflie_flights_with_different_mass_settings_report_thrust_scale_with_its_alternative(tmp_path):
    """log09 (mass setting 33.3 g) against log24 (36.8 g): one k cannot fit both, a vertical force explains
    the held-out flight about as well. Whichever is chosen, the other is reported as its alternative."""
    out = tmp_path / "gap.json"
    assert main(["gap", "diagnose", str(CRAZYFLIE / "log09.csv"), "--holdout", str(CRAZYFLIE / "log24.csv"),
                 "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    reported = {e["effect"]: e["params"] for e in document["selected"]}
    alternatives = {a["effect"]: a for a in document["alternatives"]}
    k = reported.get("thrust_scale") or alternatives["thrust_scale"]["params"]
    assert k["k"] == pytest.approx(_truth(CRAZYFLIE)["log09.csv"]["k"], rel=0.1)
    assert {"thrust_scale", "wind"} <= set(reported) | set(alternatives)
    assert "cannot separate" in document["conclusion"]


@pytest.mark.parametrize("path", sorted(CRAZYFLIE.glob("log*.csv")) + sorted(PX4_SIH.glob("*.ulg")),
                         ids=lambda p: p.name)
def test_no_real_flight_is_refused(tmp_path, path):
    out = tmp_path / "gap.json"
    argv = ["gap", "diagnose", str(path), "--holdout", str(path), "--json", str(out)]
    assert main([*argv, "--mass", str(SIH_MASS_KG)] if path.suffix == ".ulg" else argv) == 0
    document = json.loads(out.read_text())
    assert document["gap"] is not None and document["unanalysed"] == []
    for effect in (*document["selected"], *document["candidates"], *document["alternatives"]):
        assert set(effect["intervals"]) == set(effect["params"])
