"""The flight state machine of every agent, as a pure table over (N,) state arrays.

States and the legal moves between them (operator commands in capitals, events the
station detects in lower case):

    disarmed --ARM--> armed --TAKEOFF--> taking_off --takeoff_complete--> hovering
    hovering --GOAL--> mission --goal_reached--> hovering
    hovering --MANOEUVRE--> mission (flying an identification manoeuvre) --goal_reached--> hovering
    taking_off | hovering | mission --LAND--> landing --touchdown--> landed
    landed --TAKEOFF--> taking_off;  armed | landed --DISARM--> disarmed
    any --ESTOP--> estop (motors off);  estop --DISARM (on the ground)--> disarmed
    any but estop --link_lost--> link_lost --link_restored--> hovering | disarmed
    taking_off | hovering | mission | landing --vehicle_hold--> hovering (its autopilot holds on its own)
    taking_off | hovering | mission | landing --vehicle_land--> landing (its autopilot lands on its own)
    armed | landed --vehicle_disarmed--> disarmed (the vehicle disarmed itself)

A GOAL sent while taking off is kept and flown once the agent hovers. Everything here
is pure: `apply_command` returns new arrays and a reason for every refused agent, the
caller owns the state.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class FlightState(enum.IntEnum):
    """Flight state of one agent (stored as int8 in state arrays)."""

    DISARMED = 0
    ARMED = 1
    TAKING_OFF = 2
    HOVERING = 3
    MISSION = 4
    LANDING = 5
    LANDED = 6
    ESTOP = 7
    LINK_LOST = 8

    @property
    def label(self) -> str:
        """Lower-case name used by the REST API and the UI ("taking_off")."""
        return self.name.lower()


class Command(enum.IntEnum):
    """Operator commands (ARM ... ESTOP) and station events (TAKEOFF_COMPLETE ...)."""

    ARM = 0
    DISARM = 1
    TAKEOFF = 2
    LAND = 3
    GOAL = 4
    ESTOP = 5
    TAKEOFF_COMPLETE = 6
    GOAL_REACHED = 7
    TOUCHDOWN = 8
    LINK_LOST = 9
    LINK_RESTORED = 10
    MANOEUVRE = 11
    VEHICLE_HOLD = 12
    VEHICLE_LAND = 13
    VEHICLE_DISARMED = 14

    @property
    def label(self) -> str:
        return self.name.lower()


OPERATOR_COMMANDS = (
    Command.ARM, Command.DISARM, Command.TAKEOFF, Command.LAND, Command.GOAL, Command.ESTOP, Command.MANOEUVRE
)
AIRBORNE_STATES = frozenset({FlightState.TAKING_OFF, FlightState.HOVERING, FlightState.MISSION, FlightState.LANDING})
"""States in which the station flies the agent with the position controller."""
MOTORS_IDLE_STATES = frozenset({FlightState.ARMED, FlightState.LANDED})
"""Armed on the ground: rotors at idle."""
MOTORS_OFF_STATES = frozenset({FlightState.DISARMED, FlightState.ESTOP})

_ILLEGAL = -1
_S = FlightState
_C = Command

# (command, from state) -> to state; everything absent is illegal. ESTOP is added for all states below.
_TRANSITIONS: dict[tuple[Command, FlightState], FlightState] = {
    (_C.ARM, _S.DISARMED): _S.ARMED,
    (_C.DISARM, _S.ARMED): _S.DISARMED,
    (_C.DISARM, _S.LANDED): _S.DISARMED,
    (_C.DISARM, _S.ESTOP): _S.DISARMED,  # guarded: only on the ground
    (_C.TAKEOFF, _S.ARMED): _S.TAKING_OFF,
    (_C.TAKEOFF, _S.LANDED): _S.TAKING_OFF,
    (_C.LAND, _S.TAKING_OFF): _S.LANDING,
    (_C.LAND, _S.HOVERING): _S.LANDING,
    (_C.LAND, _S.MISSION): _S.LANDING,
    (_C.GOAL, _S.TAKING_OFF): _S.TAKING_OFF,  # the goal waits for the end of the take-off
    (_C.GOAL, _S.HOVERING): _S.MISSION,
    (_C.GOAL, _S.MISSION): _S.MISSION,
    (_C.MANOEUVRE, _S.HOVERING): _S.MISSION,  # a manoeuvre starts and ends at rest at the hover point
    (_C.TAKEOFF_COMPLETE, _S.TAKING_OFF): _S.HOVERING,
    (_C.GOAL_REACHED, _S.MISSION): _S.HOVERING,
    (_C.TOUCHDOWN, _S.LANDING): _S.LANDED,
    (_C.LINK_RESTORED, _S.LINK_LOST): _S.HOVERING,  # or DISARMED when on the ground
}
for _state in AIRBORNE_STATES:
    # A vehicle's own failsafe (PX4 offboard loss: AUTO.LOITER, then AUTO.LAND) is followed, not fought.
    _TRANSITIONS[(_C.VEHICLE_HOLD, _state)] = _S.HOVERING
    _TRANSITIONS[(_C.VEHICLE_LAND, _state)] = _S.LANDING
for _state in MOTORS_IDLE_STATES:
    _TRANSITIONS[(_C.VEHICLE_DISARMED, _state)] = _S.DISARMED
for _state in FlightState:
    _TRANSITIONS[(_C.ESTOP, _state)] = _S.ESTOP
    if _state not in (_S.ESTOP, _S.LINK_LOST):
        _TRANSITIONS[(_C.LINK_LOST, _state)] = _S.LINK_LOST

TRANSITION_TABLE = np.full((len(Command), len(FlightState)), _ILLEGAL, dtype=np.int8)
"""TRANSITION_TABLE[command, state] = next state, or -1 when the command is illegal there."""
for (_command, _from), _to in _TRANSITIONS.items():
    TRANSITION_TABLE[_command, _from] = _to

_VERB = {
    _C.ARM: "arm",
    _C.DISARM: "disarm",
    _C.TAKEOFF: "take off",
    _C.LAND: "land",
    _C.GOAL: "go to goal",
    _C.ESTOP: "stop",
    _C.MANOEUVRE: "fly a manoeuvre",
}
_DESCRIPTION = {
    _S.DISARMED: "is disarmed",
    _S.ARMED: "is armed on the ground",
    _S.TAKING_OFF: "is taking off",
    _S.HOVERING: "is hovering",
    _S.MISSION: "is flying a mission",
    _S.LANDING: "is landing",
    _S.LANDED: "has landed and is still armed",
    _S.ESTOP: "is in emergency stop",
    _S.LINK_LOST: "has lost its link",
}
_HINT = {
    (_C.TAKEOFF, _S.DISARMED): "arm it first",
    (_C.GOAL, _S.ARMED): "take off first",
    (_C.GOAL, _S.LANDED): "take off first",
    (_C.GOAL, _S.DISARMED): "arm and take off first",
    (_C.DISARM, _S.HOVERING): "land first, or use E-STOP",
    (_C.DISARM, _S.MISSION): "land first, or use E-STOP",
    (_C.DISARM, _S.TAKING_OFF): "land first, or use E-STOP",
    (_C.DISARM, _S.LANDING): "wait for the landing, or use E-STOP",
    (_C.ARM, _S.ESTOP): "disarm it on the ground to clear the emergency stop",
    (_C.TAKEOFF, _S.ESTOP): "disarm it on the ground to clear the emergency stop",
    (_C.MANOEUVRE, _S.DISARMED): "arm and take off first",
    (_C.MANOEUVRE, _S.ARMED): "take off first",
    (_C.MANOEUVRE, _S.LANDED): "take off first",
    (_C.MANOEUVRE, _S.TAKING_OFF): "wait until it hovers",
    (_C.MANOEUVRE, _S.MISSION): "wait until it hovers",
}


def reason(command: Command, state: FlightState, agent_id: int | str) -> str:
    """Why `command` is refused in `state`: "cannot take off: agent 3 is disarmed (arm it first)"."""
    verb = _VERB.get(command, command.label.replace("_", " "))
    text = f"cannot {verb}: agent {agent_id} {_DESCRIPTION[state]}"
    hint = _HINT.get((command, state))
    return f"{text} ({hint})" if hint else text


def is_legal(command: Command, state: FlightState) -> bool:
    """True when the table allows `command` in `state` (guards aside)."""
    return bool(TRANSITION_TABLE[command, state] != _ILLEGAL)


@dataclass(frozen=True, slots=True)
class TransitionResult:
    """Outcome of one command on N agents.

    Attributes:
        states: the new states (N,) int8; unchanged where refused or not selected.
        accepted: (N,) bool, selected agents whose transition was legal.
        refused: (N,) bool, selected agents whose transition was illegal.
        reasons: {agent index: reason} for every refused agent.
    """

    states: np.ndarray
    accepted: np.ndarray
    refused: np.ndarray
    reasons: dict[int, str]


def apply_command(
    states: np.ndarray,
    command: Command,
    selected: np.ndarray,
    *,
    on_ground: np.ndarray | None = None,
    agent_ids: list[int] | None = None,
) -> TransitionResult:
    """Apply `command` to the `selected` (N,) bool agents of `states` (N,) int.

    Args:
        states: current FlightState values (N,).
        command: the command or event.
        selected: which agents it is for.
        on_ground: (N,) bool; guards DISARM from ESTOP (on the ground only) and picks the
            state after LINK_RESTORED (DISARMED on the ground, HOVERING in the air).
            None means "all on the ground".
        agent_ids: ids used in the reasons (default: the indices).

    Returns:
        The new states and which agents accepted or refused, with reasons.
    """
    states = np.asarray(states, dtype=np.int8)
    selected = np.asarray(selected, dtype=bool)
    if states.shape != selected.shape:
        raise ValueError(f"states {states.shape} and selection {selected.shape} must have the same shape")
    ground = np.ones(states.shape, dtype=bool) if on_ground is None else np.asarray(on_ground, dtype=bool)
    target = TRANSITION_TABLE[command, states]
    legal = target != _ILLEGAL
    if command == Command.DISARM:
        legal &= (states != FlightState.ESTOP) | ground
    if command == Command.LINK_RESTORED:
        target = np.where(ground, np.int8(FlightState.DISARMED), target).astype(np.int8)
    accepted = selected & legal
    refused = selected & ~legal
    new_states = np.where(accepted, target, states).astype(np.int8)
    reasons: dict[int, str] = {}
    for index in np.flatnonzero(refused):
        agent = agent_ids[index] if agent_ids is not None else int(index)
        state = FlightState(int(states[index]))
        if command == Command.DISARM and state == FlightState.ESTOP:
            reasons[int(index)] = f"cannot disarm: agent {agent} is in emergency stop and still airborne"
        else:
            reasons[int(index)] = reason(command, state, agent)
    return TransitionResult(states=new_states, accepted=accepted, refused=refused, reasons=reasons)
