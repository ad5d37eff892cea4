"""The gap tool on the real PX4 logs of ../shared/data/ulog: a diagnosis where the log holds a flight,
an empty result with a reason naming the file where it does not (a result, not an error)."""

from __future__ import annotations

import json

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
