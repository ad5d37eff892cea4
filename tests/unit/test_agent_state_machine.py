"""The flight state machine: every (command, state) pair against an explicit table, plus properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.agents.state_machine import (
    OPERATOR_COMMANDS,
    TRANSITION_TABLE,
    Command,
    FlightState,
    apply_command,
    is_legal,
    reason,
)

pytestmark = pytest.mark.unit

S, C = FlightState, Command
# The legal moves, written out independently of the module's table.
EXPECTED = {
    (C.ARM, S.DISARMED): S.ARMED,
    (C.DISARM, S.ARMED): S.DISARMED,
    (C.DISARM, S.LANDED): S.DISARMED,
    (C.DISARM, S.ESTOP): S.DISARMED,
    (C.TAKEOFF, S.ARMED): S.TAKING_OFF,
    (C.TAKEOFF, S.LANDED): S.TAKING_OFF,
    (C.LAND, S.TAKING_OFF): S.LANDING,
    (C.LAND, S.HOVERING): S.LANDING,
    (C.LAND, S.MISSION): S.LANDING,
    (C.GOAL, S.TAKING_OFF): S.TAKING_OFF,
    (C.GOAL, S.HOVERING): S.MISSION,
    (C.GOAL, S.MISSION): S.MISSION,
    (C.MANOEUVRE, S.HOVERING): S.MISSION,
    (C.TAKEOFF_COMPLETE, S.TAKING_OFF): S.HOVERING,
    (C.GOAL_REACHED, S.MISSION): S.HOVERING,
    (C.TOUCHDOWN, S.LANDING): S.LANDED,
    (C.LINK_RESTORED, S.LINK_LOST): S.HOVERING,
    (C.VEHICLE_DISARMED, S.ARMED): S.DISARMED,
    (C.VEHICLE_DISARMED, S.LANDED): S.DISARMED,
    **{(C.VEHICLE_HOLD, state): S.HOVERING for state in (S.TAKING_OFF, S.HOVERING, S.MISSION, S.LANDING)},
    **{(C.VEHICLE_LAND, state): S.LANDING for state in (S.TAKING_OFF, S.HOVERING, S.MISSION, S.LANDING)},
    **{(C.ESTOP, state): S.ESTOP for state in S},
    **{(C.LINK_LOST, state): S.LINK_LOST for state in S if state not in (S.ESTOP, S.LINK_LOST)},
}
PAIRS = [(command, state) for command in Command for state in FlightState]


@pytest.mark.parametrize(("command", "state"), PAIRS, ids=[f"{c.label}-{s.label}" for c, s in PAIRS])
def test_every_pair_matches_the_table(command: Command, state: FlightState) -> None:
    expected = EXPECTED.get((command, state))
    result = apply_command(np.array([state]), command, np.array([True]), on_ground=np.array([False]))
    if expected is None:
        assert not is_legal(command, state)
        assert result.refused[0] and not result.accepted[0]
        assert result.states[0] == state
        assert result.reasons[0].startswith("cannot ")
    elif command == C.DISARM and state == S.ESTOP:
        # Guarded: an agent in estop is disarmed only once it is on the ground.
        assert result.refused[0]
        assert "still airborne" in result.reasons[0]
        on_ground = apply_command(np.array([state]), command, np.array([True]), on_ground=np.array([True]))
        assert on_ground.states[0] == S.DISARMED
    else:
        assert result.accepted[0], result.reasons
        expected_air = S.HOVERING if command == C.LINK_RESTORED else expected
        assert result.states[0] == expected_air


def test_link_restored_on_the_ground_is_disarmed() -> None:
    result = apply_command(np.array([S.LINK_LOST]), C.LINK_RESTORED, np.array([True]), on_ground=np.array([True]))
    assert result.states[0] == S.DISARMED


def test_reason_names_agent_verb_and_state() -> None:
    assert reason(C.TAKEOFF, S.DISARMED, 3) == "cannot take off: agent 3 is disarmed (arm it first)"
    assert reason(C.LAND, S.ARMED, 1) == "cannot land: agent 1 is armed on the ground"
    assert "land first" in reason(C.DISARM, S.MISSION, 2)


def test_swarm_command_reports_per_agent() -> None:
    states = np.array([S.DISARMED, S.ARMED, S.HOVERING, S.ESTOP], dtype=np.int8)
    selected = np.array([True, True, False, True])
    result = apply_command(states, C.TAKEOFF, selected, agent_ids=[10, 11, 12, 13])
    assert result.accepted.tolist() == [False, True, False, False]
    assert result.refused.tolist() == [True, False, False, True]
    assert result.states.tolist() == [S.DISARMED, S.TAKING_OFF, S.HOVERING, S.ESTOP]
    assert result.reasons[0] == "cannot take off: agent 10 is disarmed (arm it first)"
    assert "agent 13 is in emergency stop" in result.reasons[3]
    assert set(result.reasons) == {0, 3}


def test_shape_mismatch_is_an_error() -> None:
    with pytest.raises(ValueError, match="same shape"):
        apply_command(np.zeros(3, dtype=np.int8), C.ARM, np.ones(2, dtype=bool))


state_arrays = st.lists(st.sampled_from(list(FlightState)), min_size=1, max_size=40)


@given(state_arrays, st.sampled_from(list(Command)), st.data())
@settings(max_examples=300, deadline=None)
def test_vectorized_equals_one_by_one(states: list[FlightState], command: Command, data: st.DataObject) -> None:
    n = len(states)
    selected = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    ground = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    array = np.array(states, dtype=np.int8)
    result = apply_command(array, command, selected, on_ground=ground)
    for i in range(n):
        alone = apply_command(array[i : i + 1], command, np.array([True]), on_ground=ground[i : i + 1])
        if selected[i]:
            assert result.states[i] == alone.states[0]
            assert result.accepted[i] == alone.accepted[0]
        else:
            assert result.states[i] == array[i] and not result.accepted[i] and not result.refused[i]
    assert not np.any(result.accepted & result.refused)


@given(st.lists(st.sampled_from(list(OPERATOR_COMMANDS)), max_size=60), st.sampled_from(list(FlightState)))
@settings(max_examples=200, deadline=None)
def test_estop_is_always_reachable_and_states_stay_valid(commands: list[Command], start: FlightState) -> None:
    states = np.array([start], dtype=np.int8)
    for command in commands:
        states = apply_command(states, command, np.array([True]), on_ground=np.array([True])).states
        assert int(states[0]) in {int(s) for s in FlightState}
        stopped = apply_command(states, C.ESTOP, np.array([True]))
        assert stopped.states[0] == S.ESTOP and stopped.accepted[0]


def test_table_has_no_transition_into_an_unknown_state() -> None:
    legal = TRANSITION_TABLE[TRANSITION_TABLE >= 0]
    assert set(legal.tolist()) <= {int(s) for s in FlightState}
