"""The flight states follow a vehicle whose own autopilot takes over (PX4's offboard-loss failsafe: AUTO.LOITER,
then AUTO.LAND, then it disarms), and the operator takes it back (issue #5)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.agents.backend import Autopilot, MotorMode, Telemetry
from gcs.agents.flight import FlightManager, FlightSettings
from gcs.agents.state_machine import Command, FlightState
from gcs.types import QuadState

pytestmark = pytest.mark.unit

S, A = FlightState, Autopilot


def _telemetry(position, autopilot, *, on_ground=False, motors_off=False) -> Telemetry:
    position = np.atleast_2d(np.asarray(position, dtype=float))
    n = position.shape[0]
    return Telemetry(
        state=QuadState.at_rest(position),
        on_ground=np.full(n, on_ground),
        link_ok=np.ones(n, dtype=bool),
        motors_off=np.full(n, motors_off),
        motors_off_at_s=np.full(n, np.nan),
        autopilot=np.asarray(autopilot, dtype=np.int8),
    )


def _flying(state: FlightState = S.MISSION) -> FlightManager:
    flight = FlightManager(1, FlightSettings(), agent_ids=[0])
    flight.states[:] = state
    flight.goal[:] = [[-4.0, 1.0, 1.2]]
    flight.detect_events(0.0, _telemetry([0.0, 0.0, 1.2], [A.FOLLOWING]))
    return flight


ONE = np.array([True])


def test_failsafe_hold_then_land_then_disarm_is_followed() -> None:
    flight = _flying()
    where = [1.0, 2.0, 1.2]
    assert Command.VEHICLE_HOLD in flight.detect_events(1.0, _telemetry(where, [A.HOLDING]))
    assert flight.states[0] == S.HOVERING and np.all(np.isnan(flight.goal[0]))  # no "arrived" read
    assert flight.motor_modes()[0] == MotorMode.AUTOPILOT  # streamed, but OFFBOARD not requested
    assert flight.references(1.0, _telemetry(where, [A.HOLDING]), None).position[0].tolist() == where
    assert flight.detect_events(1.5, _telemetry(where, [A.HOLDING])) == []  # once, not every tick
    assert Command.VEHICLE_LAND in flight.detect_events(3.0, _telemetry(where, [A.LANDING]))
    assert flight.states[0] == S.LANDING and flight.motor_modes()[0] == MotorMode.AUTOPILOT
    reference = flight.references(3.0, _telemetry(where, [A.LANDING]), None)
    assert reference.position[0, :2].tolist() == where[:2]  # our landing goes down from where it is
    ground = [1.0, 2.0, 0.0]
    flight.detect_events(5.0, _telemetry(ground, [A.LANDING], on_ground=True))
    assert Command.TOUCHDOWN in flight.detect_events(5.5, _telemetry(ground, [A.LANDING], on_ground=True))
    assert flight.states[0] == S.LANDED
    # PX4 disarms 1 s after landing (COM_DISARM_LAND): the agent is disarmed too.
    off = _telemetry(ground, [A.FOLLOWING], on_ground=True, motors_off=True)
    assert Command.VEHICLE_DISARMED in flight.detect_events(6.5, off)
    assert flight.states[0] == S.DISARMED


def test_a_goal_takes_a_holding_vehicle_back() -> None:
    flight = _flying(S.HOVERING)
    holding = _telemetry([1.0, 2.0, 1.2], [A.HOLDING])
    flight.detect_events(1.0, holding)
    assert flight.motor_modes()[0] == MotorMode.AUTOPILOT
    result = flight.command(Command.GOAL, ONE, holding, 1.2, goal=np.array([[0.0, 0.0, 1.0]]))
    assert result.accepted[0] and flight.states[0] == S.MISSION
    assert flight.motor_modes()[0] == MotorMode.FLY  # the backend requests OFFBOARD again
    # The report is still the stale HOLDING on the next tick, then switching: no new take-over.
    assert flight.detect_events(1.22, holding) == []
    assert flight.detect_events(1.24, _telemetry([1.0, 2.0, 1.2], [A.SWITCHING])) == []
    assert flight.states[0] == S.MISSION
    # OFFBOARD refused for good: the vehicle holds again, and so does the agent.
    assert Command.VEHICLE_HOLD in flight.detect_events(3.0, holding)
    assert flight.states[0] == S.HOVERING


def test_offboard_refused_on_the_ground_ends_the_take_off_as_landed() -> None:
    flight = FlightManager(1, FlightSettings(), agent_ids=[0])
    flight.states[:] = S.ARMED
    ground = _telemetry([0.0, 0.0, 0.0], [A.SWITCHING], on_ground=True)
    flight.command(Command.TAKEOFF, ONE, ground, 0.0)
    flight.detect_events(0.0, ground)
    assert Command.VEHICLE_LAND in flight.detect_events(3.0, _telemetry([0.0, 0.0, 0.0], [A.HOLDING], on_ground=True))
    assert flight.states[0] == S.LANDING
    refused = _telemetry([0.0, 0.0, 0.0], [A.HOLDING], on_ground=True)
    flight.detect_events(3.1, refused)
    assert Command.TOUCHDOWN in flight.detect_events(3.5, refused)
    assert flight.states[0] == S.LANDED  # the operator can take off again (a fresh OFFBOARD request)


def test_the_climb_waits_for_offboard() -> None:
    flight = FlightManager(1, FlightSettings(takeoff_speed_m_s=0.5), agent_ids=[0])
    flight.states[:] = S.ARMED
    ground = _telemetry([0.0, 0.0, 0.0], [A.SWITCHING], on_ground=True)
    flight.command(Command.TAKEOFF, ONE, ground, 0.0)
    flight.detect_events(1.0, ground)  # OFFBOARD not accepted yet after 1 s
    assert flight.references(1.0, ground, None).position[0, 2] == pytest.approx(0.0)
    following = _telemetry([0.0, 0.0, 0.0], [A.FOLLOWING], on_ground=True)
    flight.detect_events(1.2, following)
    # The ramp started at the last tick the vehicle was still switching (1.0 s): 0.4 s at 0.5 m/s.
    assert flight.references(1.4, following, None).position[0, 2] == pytest.approx(0.5 * 0.4)


def test_arming_is_not_undone_by_a_heartbeat_that_still_says_disarmed() -> None:
    flight = FlightManager(1, FlightSettings(), agent_ids=[0])
    stale = _telemetry([0.0, 0.0, 0.0], [A.FOLLOWING], on_ground=True, motors_off=True)
    flight.command(Command.ARM, ONE, stale, 0.0)
    assert flight.detect_events(0.1, stale) == [] and flight.states[0] == S.ARMED
    armed = _telemetry([0.0, 0.0, 0.0], [A.SWITCHING], on_ground=True)
    flight.detect_events(0.5, armed)
    # Armed too long without a take-off (PX4 COM_DISARM_PRFLT): the vehicle disarms itself, so does the agent.
    assert Command.VEHICLE_DISARMED in flight.detect_events(11.0, stale)
    assert flight.states[0] == S.DISARMED


def test_simulated_agents_report_nothing_and_nothing_changes() -> None:
    flight = _flying()
    telemetry = _telemetry([0.0, 0.0, 1.2], [A.FOLLOWING])
    no_report = Telemetry(telemetry.state, telemetry.on_ground, telemetry.link_ok, telemetry.motors_off,
                          telemetry.motors_off_at_s)  # fmt: skip
    assert no_report.autopilot_modes().tolist() == [A.FOLLOWING]
    assert flight.detect_events(1.0, no_report) == [] and flight.states[0] == S.MISSION
