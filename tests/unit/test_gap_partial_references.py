"""Partial reference columns are read, used where present and reported as such (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.flightlog import read_flight_log, write_flight_log
from gcs.geometry import yaw_from_quat
from gcs.sim2real.closed_loop import complete_reference
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.inputs import load_flight_logs
from tests.unit.gap_helpers import flatness_log

pytestmark = pytest.mark.unit


def _with_position_references(tmp_path, rng, name: str):
    log = flatness_log("sway", rng, source=name)
    path = write_flight_log(tmp_path / name, log)
    lines = path.read_text().splitlines()
    header = lines[0] + ",sp_px,sp_py,sp_pz"
    rows = [line + "".join(f",{float(v)!r}" for v in p) for line, p in zip(lines[1:], log.position, strict=True)]
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def test_a_log_with_position_references_only_is_read_used_and_reported(tmp_path, rng):
    fit, hold = _with_position_references(tmp_path, rng, "fit.csv"), _with_position_references(tmp_path, rng, "h.csv")
    log = read_flight_log(fit)  # refused before: "reference columns are incomplete"
    assert log.reference is not None
    assert np.all(np.isfinite(log.reference[:, :3])) and np.all(np.isnan(log.reference[:, 3:]))
    document = diagnose([[log]], [[g] for g in load_flight_logs([hold])]).to_json()
    assert [f["reference_columns"] for f in document["files"]] == [["sp_px", "sp_py", "sp_pz"]] * 2
    reference, filled = complete_reference(log)
    assert np.all(reference[:, 3:9] == 0.0)
    np.testing.assert_allclose(reference[:, 9], yaw_from_quat(log.quaternion))
    assert filled[0] == "sp_vx: zero feed-forward" and filled[-1] == "sp_yaw: the logged yaw"
    again = read_flight_log(write_flight_log(tmp_path / "again.csv", log))  # only the present columns are written
    np.testing.assert_allclose(again.reference[:, :3], log.reference[:, :3])
    assert "sp_vx" not in (tmp_path / "again.csv").read_text().splitlines()[0]


def test_a_log_without_position_references_cannot_fly_the_closed_loop(rng):
    log = flatness_log("sway", rng)
    with pytest.raises(ValueError, match="no sp_px, sp_py, sp_pz reference columns"):
        complete_reference(log)
