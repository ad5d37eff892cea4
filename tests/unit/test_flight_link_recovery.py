"""A mission ends with the link: after LINK_RESTORED the agent hovers where it is, without a goal,
so "hovering" never reads as "arrived" (tests/integration/test_physical_agents.py saw agents 5 m short)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.agents.backend import Telemetry
from gcs.agents.flight import FlightManager, FlightSettings
from gcs.agents.state_machine import Command, FlightState
from gcs.types import QuadState

pytestmark = pytest.mark.unit


def _telemetry(position: np.ndarray) -> Telemetry:
    n = position.shape[0]
    return Telemetry(
        state=QuadState.at_rest(position),
        on_ground=np.zeros(n, dtype=bool),
        link_ok=np.ones(n, dtype=bool),
        motors_off=np.zeros(n, dtype=bool),
        motors_off_at_s=np.full(n, np.nan),
    )


def test_link_restored_mid_mission_hovers_in_place_and_drops_the_goal() -> None:
    flight = FlightManager(2, FlightSettings(), agent_ids=[0, 1])
    flight.states[:] = FlightState.MISSION
    flight.goal[:] = [[-4.0, 1.0, 1.2], [-4.0, 2.0, 1.2]]
    midway = _telemetry(np.array([[1.0, 1.0, 1.2], [0.5, 2.0, 1.2]]))
    lost = np.array([True, False])
    flight.command(Command.LINK_LOST, lost, midway, 10.0)
    assert flight.states.tolist() == [FlightState.LINK_LOST, FlightState.MISSION]
    flight.command(Command.LINK_RESTORED, lost, midway, 12.0)
    assert flight.states[0] == FlightState.HOVERING
    assert np.all(np.isnan(flight.goal[0]))  # the mission is over, not "reached"
    assert flight.goal[1].tolist() == [-4.0, 2.0, 1.2]  # the other agent flies on
    reference = flight.references(12.0, midway, None)
    assert reference.position[0].tolist() == [1.0, 1.0, 1.2]  # it holds where the link came back
