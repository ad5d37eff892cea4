"""A simulated flight recorded to MCAP, exported per agent, reads back as the flight it was."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.cli import main
from gcs.control import make_controller
from gcs.control.references import make_reference
from gcs.flightlog import read_flight_log
from gcs.headless.loop import fly
from gcs.recording.recorder import POSITION_DECIMALS, SessionRecorder
from gcs.sim_agents import Simulator
from gcs.types import AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import load_vehicle

pytestmark = pytest.mark.integration


def test_export_of_a_recorded_flight(tmp_path, capsys):
    vehicle = load_vehicle("nuswarm")
    reference = make_reference("lemniscate").for_agents(np.array([[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]]))
    start = reference.sample(0.0)
    sim = Simulator(vehicle, 2, initial_state=QuadState.at_rest(start.position))
    record = fly(sim, make_controller("rpt", sim.params), reference.sample, 4.0)
    ids = ["a", "b"]
    path = tmp_path / "session.mcap"
    with SessionRecorder(path) as recorder:
        recorder.record_agents(0.0, ids, ["physical", "virtual"], ["nuswarm"] * 2, sim.params.mass, np.full(2, 0.1))
        for k, t in enumerate(record.t):
            state = QuadState(
                record.position[k], record.velocity[k], record.quaternion[k], record.body_rates[k], np.zeros((2, 4))
            )
            recorder.record_states(t, ids, ["mission"] * 2, state)
            ref = TrajectorySample(
                record.reference.position[k],
                record.reference.velocity[k],
                record.reference.acceleration[k],
                record.reference.yaw[k],
            )
            recorder.record_references(t, ids, ref)
            recorder.record_setpoints(
                t, ids, AttitudeTarget(record.thrust[k], record.quaternion[k], np.zeros((2, 3)), np.zeros((2, 3)))
            )
    out = tmp_path / "b.csv"
    assert main(["export", str(path), "--agent", "b", "--csv", str(out)]) == 0
    log = read_flight_log(out)
    assert log.meta["kind"] == "virtual" and log.meta["mass"] == pytest.approx(0.195)
    np.testing.assert_allclose(log.t, record.t, atol=1e-9)
    np.testing.assert_allclose(log.position, record.position[:, 1], atol=10**-POSITION_DECIMALS)
    np.testing.assert_allclose(log.thrust, record.thrust[:, 1], atol=10**-POSITION_DECIMALS)
    assert log.reference is not None
    np.testing.assert_allclose(log.reference[:, :3], record.reference.position[:, 1], atol=10**-POSITION_DECIMALS)
    assert main(["export", str(path), "--agent", "zz", "--csv", str(out)]) == 2
    assert "no agent 'zz'; agents: a, b" in capsys.readouterr().err
