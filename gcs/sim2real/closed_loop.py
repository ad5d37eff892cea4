"""Closed-loop gap: the logged references flown by our Simulator, nominal vs fitted effects, against the log.

For each log with position-controller references (sp_* columns) the Simulator starts from the
logged initial state, a controller tracks the logged references at the log rate (zero-order
hold), once with the nominal vehicle and once with the fitted effects (two agents of one
vectorized simulation, far apart), and the simulated positions are compared with the logged
ones: RMS position error [m] over the flight. Uses the simulator and controllers, so it sits
above the pure analysis modules.

Partial references are used as far as they go: the position references (sp_px, sp_py, sp_pz)
are needed; absent velocity and acceleration references are zero feed-forward and an absent
sp_yaw is the logged yaw. Each flight's entry says which columns were used and what was filled.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gcs.control.registry import make_controller
from gcs.flightlog import REFERENCE_COLUMNS, FlightLog
from gcs.geometry import quat_normalize, yaw_from_quat
from gcs.headless.loop import closed_loop
from gcs.sim_agents import Simulator
from gcs.types import QuadState, TrajectorySample
from gcs.vehicle import EffectsConfig, VehicleConfig

_SEPARATION_M = 200.0


def fly_references(
    log: FlightLog,
    vehicles: Sequence[VehicleConfig],
    *,
    controller: str = "rpt",
    controller_config: Mapping[str, Any] | None = None,
) -> np.ndarray:
    """Positions [m; ENU] (V, T, 3) of each vehicle flying the log's references from its initial state."""
    reference, _filled = complete_reference(log)
    n = len(vehicles)
    offset = np.zeros((n, 3))
    offset[:, 0] = _SEPARATION_M * np.arange(n)
    dt = float(np.median(np.diff(log.t)))
    velocity0 = (log.position[min(5, len(log) - 1)] - log.position[0]) / (dt * min(5, len(log) - 1))
    state = QuadState(
        position=log.position[0] + offset,
        velocity=np.tile(velocity0, (n, 1)),
        quaternion=np.tile(quat_normalize(log.quaternion[0]), (n, 1)),
        body_rates=np.zeros((n, 3)),
        rotor_speeds=np.array([[v.hover_rotor_speed_rad_s] * 4 for v in vehicles]),
    )
    sim = Simulator(list(vehicles), initial_state=state)
    control = make_controller(controller, sim.params, controller_config)
    steps = max(round(dt * sim.rate_hz), 1)
    out = np.zeros((n, len(log), 3))

    def target(k: int, _time_s: float, _state: QuadState) -> TrajectorySample:
        row = reference[k]
        return TrajectorySample(
            position=np.tile(row[0:3], (n, 1)) + offset,
            velocity=np.tile(row[3:6], (n, 1)),
            acceleration=np.tile(row[6:9], (n, 1)),
            yaw=np.full(n, row[9]),
        )

    for tick in closed_loop(sim, control, target, ticks=len(log), control_dt_s=dt, steps_per_control=steps):
        out[:, tick.index] = tick.state.position - offset
    return out


def complete_reference(log: FlightLog) -> tuple[np.ndarray, list[str]]:
    """The log's references (T, 10) with absent columns filled (module doc), and what was filled.

    Raises:
        ValueError: the log has no position references (sp_px, sp_py, sp_pz).
    """
    if log.reference is None or not np.all(np.isfinite(log.reference[:, 0:3])):
        raise ValueError(f"{log.source}: no sp_px, sp_py, sp_pz reference columns; the closed-loop gap needs them")
    reference = log.reference.copy()
    filled = []
    for i, name in enumerate(REFERENCE_COLUMNS[3:], start=3):
        if np.all(np.isfinite(reference[:, i])):
            continue
        if name == "sp_yaw":
            reference[:, i] = yaw_from_quat(quat_normalize(log.quaternion))
            filled.append("sp_yaw: the logged yaw")
        else:
            reference[:, i] = 0.0
            filled.append(f"{name}: zero feed-forward")
    return reference, filled


def closed_loop_gap(
    logs: Sequence[FlightLog],
    vehicle: VehicleConfig,
    effects: EffectsConfig,
    *,
    controller: str = "rpt",
    controller_config: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """RMS position error [m] of the simulated against the logged flights, nominal ("before") and fitted ("after")."""
    nominal = vehicle.with_effects(EffectsConfig())
    fitted = vehicle.with_effects(effects)
    flights = []
    squared = np.zeros(2)
    count = 0
    skipped = []
    for log in logs:
        try:
            _reference, filled = complete_reference(log)
        except ValueError as missing:
            skipped.append(str(missing))
            continue
        simulated = fly_references(log, [nominal, fitted], controller=controller, controller_config=controller_config)
        error = np.sum((simulated - log.position[None]) ** 2, axis=2)  # (2, T)
        squared += error.sum(axis=1)
        count += error.shape[1]
        rms = np.sqrt(error.mean(axis=1))
        flights.append({"flight": log.source, "before": float(rms[0]), "after": float(rms[1]),
                        "references_filled": filled})
    if not count:
        return {"flights": [], "note": "no log has sp_px, sp_py, sp_pz reference columns", "skipped": skipped}
    total = np.sqrt(squared / count)
    return {"before": float(total[0]), "after": float(total[1]), "flights": flights, "skipped": skipped,
            "units": "RMS position error of the simulated flight against the log [m]", "controller": controller}
