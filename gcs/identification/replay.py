"""Re-fly logged flights in simulation: the references a flight log recorded (sp_* columns), closed loop.

Used to score a model (nominal or twin) against a real flight when only its log is at hand:
the model starts in a hover at the log's first reference position, flies the logged position-controller
references with the controller built from the nominal config, and its trajectory is compared
with the logged positions (RMS distance [m]). References are linearly interpolated between log
samples; jerk, which the logs lack and RPT uses for its body-rate feed-forward, is the
central difference of the logged acceleration references.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.control.references.base import Reference
from gcs.control.registry import make_controller
from gcs.flightlog import FlightLog
from gcs.headless.loop import fly
from gcs.sim_agents import Simulator
from gcs.types import QuadState, TrajectorySample
from gcs.vehicle import VehicleConfig, VehicleParams

BATCH_SPACING_M = 200.0
"""Replayed flights share one vectorized simulator this far apart along x [m]."""
REPLAY_CONTROL_RATE_HZ = 100.0


@dataclass(frozen=True, eq=False)
class LoggedReference(Reference):
    """The sp_* columns of a flight log as a reference (time from the log's first sample)."""

    t_log: np.ndarray
    columns: np.ndarray
    """(T, 10): sp_px, sp_py, sp_pz, sp_vx, sp_vy, sp_vz, sp_ax, sp_ay, sp_az, sp_yaw."""
    jerk: np.ndarray
    """(T, 3) [m/s^3]: d(sp_a)/dt by central differences."""

    @staticmethod
    def of(log: FlightLog) -> LoggedReference:
        if log.reference is None:
            raise ValueError(f"{log.source}: no sp_* reference columns; it cannot be re-flown")
        t = log.t - log.t[0]
        return LoggedReference(t, log.reference, np.gradient(log.reference[:, 6:9], t, axis=0))

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        flat = t.reshape(-1)
        values = np.stack([np.interp(flat, self.t_log, self.columns[:, k]) for k in range(10)], axis=-1)
        values = values.reshape(*t.shape, 10)
        jerk = np.stack([np.interp(flat, self.t_log, self.jerk[:, k]) for k in range(3)], axis=-1).reshape(*t.shape, 3)
        return TrajectorySample(position=values[..., 0:3], velocity=values[..., 3:6], acceleration=values[..., 6:9],
                                yaw=values[..., 9], yaw_rate=np.zeros(t.shape), jerk=jerk)


def replay(logs: Sequence[FlightLog], models: Sequence[VehicleConfig], nominal: VehicleConfig) -> np.ndarray:
    """Fly every log's references with every model; returns positions (M, L, T_max, 3) [m], NaN past each log's end."""
    references = [LoggedReference.of(log) for log in logs]
    pairs = [(m, k) for m in range(len(models)) for k in range(len(logs))]
    offsets = np.array([[BATCH_SPACING_M * i, 0.0, 0.0] for i in range(len(pairs))])
    duration = max(float(log.t[-1] - log.t[0]) for log in logs)

    def reference(t: float) -> TrajectorySample:
        parts = [references[k].sample(t) for _, k in pairs]
        return TrajectorySample(
            position=np.stack([p.position for p in parts]) + offsets,
            velocity=np.stack([p.velocity for p in parts]),
            acceleration=np.stack([p.acceleration for p in parts]),
            yaw=np.array([float(p.yaw) for p in parts]),
            yaw_rate=np.zeros(len(parts)),
            jerk=np.stack([p.jerk for p in parts]),
        )

    # Start where the reference starts (a hover before the manoeuvre): the logged first position carries mocap noise.
    start = np.stack([references[k].columns[0, :3] for _, k in pairs]) + offsets
    configs = [models[m] for m, _ in pairs]
    hover = np.array([c.hover_rotor_speed_rad_s for c in configs])
    sim = Simulator(configs, initial_state=QuadState.at_rest(start, rotor_speed_rad_s=hover))
    control = make_controller("rpt", VehicleParams.repeat(nominal, len(pairs)))
    record = fly(sim, control, reference, duration, control_rate_hz=REPLAY_CONTROL_RATE_HZ)
    out = np.full((len(models), len(logs), record.t.shape[0], 3), np.nan)
    for i, (m, k) in enumerate(pairs):
        inside = record.t <= logs[k].t[-1] - logs[k].t[0] + 1e-9
        out[m, k, inside] = record.position[inside, i] - offsets[i]
    return out


def replay_errors(logs: Sequence[FlightLog], flown: np.ndarray) -> np.ndarray:
    """RMS distance [m] between each model's replay and each log's positions, (M, L)."""
    errors = np.zeros(flown.shape[:2])
    for k, log in enumerate(logs):
        steps = flown.shape[2]
        t_replay = np.arange(steps) / REPLAY_CONTROL_RATE_HZ
        for m in range(flown.shape[0]):
            valid = np.isfinite(flown[m, k, :, 0])
            logged = np.stack([np.interp(t_replay[valid], log.t - log.t[0], log.position[:, a]) for a in range(3)], 1)
            errors[m, k] = float(np.sqrt(np.mean(np.sum((flown[m, k, valid] - logged) ** 2, axis=1))))
    return errors
