"""Live shadow twins on the simulated clock: the gap grows for a stand-in with hidden effects, ~0 otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.agents.state_machine import Command
from gcs.app.assembly import build
from gcs.app.settings import ServerSettings, SwarmGroupConfig, TwinConfig
from gcs.observers.twins import FITTED, NOMINAL
from gcs.station.commands import OperatorCommand
from gcs.vehicle import load_vehicle

pytestmark = pytest.mark.unit

PHYSICS_HZ = 500
HIDDEN = 0  # a stand-in flying nuswarm_physical (rotor drag, 7% thrust loss): its nominal twin drifts
EXACT = 1  # a stand-in flying the nominal nuswarm model: its twin is the same model


def _assembly(resync_interval_s: float | None):
    settings = ServerSettings(
        world="empty", planner="direct", ui=False,
        swarm=[
            SwarmGroupConfig(count=1, kind="physical", vehicle="nuswarm_physical"),
            SwarmGroupConfig(count=1, kind="physical", vehicle="nuswarm"),
            SwarmGroupConfig(count=1, kind="virtual"),
        ],
        twins=TwinConfig(resync_interval_s=resync_interval_s),
    )
    assembly = build(settings)
    station = assembly.station
    assert station.execute(OperatorCommand(Command.ARM)).error is None
    return assembly


def _nominal(assembly):
    return {snap.name: snap for snap in assembly.twins.snapshots()}[NOMINAL]


def test_twins_are_held_on_the_ground_and_cover_physical_agents_only() -> None:
    assembly = _assembly(1.0)
    assembly.scheduler.run_steps(PHYSICS_HZ // 2)
    snap = _nominal(assembly)
    assert snap.rows.tolist() == [0, 1]  # the virtual agent has no twin
    assert snap.vehicles == ("nuswarm_physical", "nuswarm")
    assert not snap.flying.any() and np.all(snap.gap_m == 0.0)
    assert np.allclose(snap.position_m, assembly.station.telemetry.state.position[:2])


def test_gap_grows_in_flight_for_hidden_effects_and_stays_zero_for_the_nominal_model() -> None:
    assembly = _assembly(None)  # no periodic re-synchronisation: the open-loop gap since take-off
    station, scheduler = assembly.station, assembly.scheduler
    station.execute(OperatorCommand(Command.TAKEOFF))
    gaps = []
    for _ in range(6):
        scheduler.run_steps(PHYSICS_HZ // 2)
        gaps.append(_nominal(assembly).gap_m.copy())
    gaps_m = np.array(gaps)
    assert np.all(np.diff(gaps_m[:, HIDDEN]) > 0.0), gaps_m[:, HIDDEN]
    assert gaps_m[-1, HIDDEN] > 0.3  # 3 s of a 7% thrust error alone is ~0.3 m
    assert gaps_m[:, EXACT].max() < 1e-6


def test_periodic_resync_bounds_the_gap_and_a_fitted_twin_closes_it() -> None:
    assembly = _assembly(1.0)
    station, scheduler = assembly.station, assembly.scheduler
    # The fitted twin of the hidden stand-in is its true model: the gap should vanish.
    assembly.twins.load_fitted([HIDDEN], load_vehicle("nuswarm_physical"), station.telemetry.state)
    station.execute(OperatorCommand(Command.TAKEOFF))
    scheduler.run_steps(PHYSICS_HZ * 3)
    station.execute(OperatorCommand(Command.GOAL, (HIDDEN,), goal_m=(-6.0, 0.0, 2.0)))
    peaks = []
    for _ in range(8):
        scheduler.run_steps(PHYSICS_HZ // 2)
        snaps = {snap.name: snap for snap in assembly.twins.snapshots()}
        nominal, fitted = snaps[NOMINAL], snaps[FITTED]
        assert nominal.since_resync_s.max() <= 1.0 + 1e-9
        peaks.append((nominal.peak_gap_m[HIDDEN], fitted.peak_gap_m[0]))
    nominal_peak, fitted_peak = np.max(peaks, axis=0)
    assert 0.02 < nominal_peak < 0.5, nominal_peak  # a 1 s prediction error, not a drift
    assert fitted_peak < 0.05 * nominal_peak, (fitted_peak, nominal_peak)
    assert assembly.twins.sets[NOMINAL].resyncs > 0
