"""The gap tool on the real PX4 logs of ../shared/data/ulog: a diagnosis where the log holds a flight,
a clear reason naming the file where it does not."""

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
        ("sample.ulg", "no vehicle_land_detected topic"),  # bench log, never flown
        ("sample_logging_tagged_and_default_params.ulg", "never left the ground"),
        ("sample_log_small.ulg", "column 'thrust'"),  # VTOL: its multicopter thrust does not explain its motion
    ],
)
def test_logs_without_an_analysable_flight_are_refused_with_a_reason(capsys, name, reason):
    log = ULOGS / name
    assert main(["gap", "diagnose", str(log), "--holdout", str(log), "--mass", str(MASS_KG)]) == 2
    error = capsys.readouterr().err
    assert name in error and reason in error


def test_ulog_without_mass_is_refused(capsys):
    log = ULOGS / "sample_px4_events.ulg"
    assert main(["gap", "diagnose", str(log), "--holdout", str(log)]) == 2
    assert "give --mass" in capsys.readouterr().err
