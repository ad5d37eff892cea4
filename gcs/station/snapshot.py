"""A consistent read-only picture of the station for the REST API and the UI, arrays (N, ...)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.agents.state_machine import FlightState
from gcs.geometry import yaw_from_quat
from gcs.planning.base import PlanStatus
from gcs.station.station import Station

STATE_LABELS = tuple(state.label for state in FlightState)
PLAN_LABELS = {int(status): status.name.lower() for status in PlanStatus}


@dataclass(frozen=True, slots=True)
class StationSnapshot:
    """The station at one instant.

    Attributes:
        time_s: station time [s].
        states: FlightState values (N,) int8.
        position_m, velocity_m_s, reference_m, goal_m: (N, 3) [m], [m/s], [m], [m] (NaN: no goal).
        quaternion: (N, 4) wxyz body->world.
        yaw_rad, speed_m_s, tracking_error_m: (N,).
        on_ground, link_ok, motors_off, colliding: (N,) bool.
        motors_off_at_s: (N,) monotonic [s], NaN if never.
        obstacle_clearance_m: (N,) [m].
        plan_status: (N,) PlanStatus values.
        reasons: per agent, why it is not flying normally (link lost, mocap dropout, ...), or "".
    """

    time_s: float
    states: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    quaternion: np.ndarray
    reference_m: np.ndarray
    goal_m: np.ndarray
    yaw_rad: np.ndarray
    speed_m_s: np.ndarray
    tracking_error_m: np.ndarray
    on_ground: np.ndarray
    link_ok: np.ndarray
    motors_off: np.ndarray
    motors_off_at_s: np.ndarray
    colliding: np.ndarray
    obstacle_clearance_m: np.ndarray
    plan_status: np.ndarray
    reasons: tuple[str, ...] = ()

    def state_label(self, index: int) -> str:
        return STATE_LABELS[int(self.states[index])]


def take_snapshot(station: Station) -> StationSnapshot:
    """Copy what the REST API and the UI show (motors flags read live: an e-stop shows at once)."""
    telemetry = station.telemetry
    live = station.fleet.telemetry() if station.fleet.count else telemetry
    state = telemetry.state
    return StationSnapshot(
        time_s=station.time_s,
        states=station.flight.states.copy(),
        position_m=state.position.copy(),
        velocity_m_s=state.velocity.copy(),
        quaternion=state.quaternion.copy(),
        reference_m=station.reference.position.copy(),
        goal_m=station.flight.goal.copy(),
        yaw_rad=yaw_from_quat(state.quaternion),
        speed_m_s=np.linalg.norm(state.velocity, axis=1),
        tracking_error_m=np.linalg.norm(station.reference.position - state.position, axis=1),
        on_ground=telemetry.on_ground.copy(),
        link_ok=telemetry.link_ok.copy(),
        motors_off=live.motors_off.copy(),
        motors_off_at_s=live.motors_off_at_s.copy(),
        colliding=station.collisions.colliding.copy(),
        obstacle_clearance_m=station.collisions.obstacle_clearance_m.copy(),
        plan_status=station.plan_status.copy(),
        reasons=tuple(station.fleet.status_reasons()),
    )
