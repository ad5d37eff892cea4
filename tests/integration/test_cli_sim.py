"""`gcs sim` end to end: the written logs read back through the flight-log reader."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from gcs.cli import main
from gcs.flightlog import read_flight_log

pytestmark = pytest.mark.integration


def test_sim_writes_readable_logs_and_plot(tmp_path, capsys):
    out = tmp_path / "run.csv"
    code = main(
        ["sim", "--agents", "2", "--duration", "3", "--reference", "hover", "--out", str(out), "--no-progress"]
    )
    assert code == 0
    logs = [read_flight_log(tmp_path / f"run_agent{i}.csv") for i in range(2)]
    for agent, log in enumerate(logs):
        assert log.meta["agent_id"] == str(agent)
        assert log.meta["mass"] == pytest.approx(0.195)
        assert log.reference is not None and log.velocity is not None
        assert len(log) == 150  # 3 s at 50 Hz
        # Hovering: stays within a few centimetres of its reference and thrust near the weight.
        assert np.max(np.linalg.norm(log.position - log.reference[:, :3], axis=1)) < 0.05
        assert np.median(log.thrust) == pytest.approx(0.195 * 9.80665, rel=0.05)
    assert not np.allclose(logs[0].position, logs[1].position)
    assert (tmp_path / "run.png").stat().st_size > 10_000
    assert "max error" in capsys.readouterr().out


def test_console_script_entry_point(tmp_path):
    out = tmp_path / "c.csv"
    result = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "sim", "--duration", "1", "--out", str(out), "--no-progress"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert read_flight_log(out).t[-1] == pytest.approx(0.98)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sim", "--vehicle", "no_such_drone"], "unknown vehicles config 'no_such_drone'"),
        (["sim", "--agents", "0"], "--agents must be at least 1"),
        (["sim", "--param", "radius_m"], "expected KEY=VALUE"),
        (["sim", "--param", "wingspan=2"], "reference 'circle'"),
    ],
)
def test_bad_arguments_fail_with_a_reason(tmp_path, capsys, argv, message):
    assert main([*argv, "--out", str(tmp_path / "x.csv"), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
