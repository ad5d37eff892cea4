"""Synthetic flight logs from our own Simulator, for validating the gap tool (not used by it).

A flight is a reference pattern flown by a controller (RPT by default) at `control_rate_hz`
on the `Simulator` at 500 Hz, logged like a mocap setup: positions with white noise
(`position_noise_m`, 1 mm by default), attitude with small rotation noise, the commanded
collective thrust and the position-controller references (sp_* columns). A job with
`takeoff_landing` starts and ends on the ground with the motors at idle and the take-off and
landing kept in the log (`TakeoffLanding`). The random generator is injected; nothing here
reads a clock.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.control.base import Controller
from gcs.control.references.base import Reference
from gcs.control.references.curves import Circle, Lemniscate
from gcs.control.registry import load_controller_config, make_controller
from gcs.flightlog import FlightLog
from gcs.geometry import quat_multiply, quat_normalize
from gcs.headless.loop import closed_loop
from gcs.sim_agents import Simulator
from gcs.types import GRAVITY_M_S2, AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import EffectsConfig, VehicleConfig

PATTERNS = ("hover", "steps", "circle_slow", "circle_medium", "circle_fast", "lemniscate", "ground", "stacked")
"""Flight patterns; 'stacked' flies two agents, the lower one passing under the upper one."""


@dataclass(frozen=True, eq=False)
class Waypoints(Reference):
    """Hold each waypoint (K, 3) [m] for `hold_s`, moving between them by a min-jerk blend over `move_s`."""

    points: np.ndarray
    hold_s: float = 2.0
    move_s: float = 1.2
    yaw_rad: float = 0.0

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        period = self.hold_s + self.move_s
        count = self.points.shape[0]
        k = np.floor(t / period).astype(int)
        local = t - k * period - self.hold_s
        start = self.points[k % count]
        goal = self.points[(k + 1) % count]
        s = np.clip(local / self.move_s, 0.0, 1.0)[..., None]
        moving = ((local > 0) & (local < self.move_s))[..., None]
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        d1 = np.where(moving, (30 * s**2 - 60 * s**3 + 30 * s**4) / self.move_s, 0.0)
        d2 = np.where(moving, (60 * s - 180 * s**2 + 120 * s**3) / self.move_s**2, 0.0)
        d3 = np.where(moving, (60 - 360 * s + 360 * s**2) / self.move_s**3, 0.0)
        delta = goal - start
        return TrajectorySample(
            position=start + blend * delta,
            velocity=d1 * delta,
            acceleration=d2 * delta,
            yaw=np.full(t.shape, self.yaw_rad),
            yaw_rate=np.zeros(t.shape),
            jerk=d3 * delta,
        )


IDLE_THRUST_FRACTION = 0.1
"""Thrust command while the motors idle on the ground, as a fraction of the weight."""
GROUND_S = 1.5
"""Time on the ground with the motors idling before take-off and after landing [s]."""
CLIMB_S = 3.0
"""Duration of the climb from the ground and of the descent back to it [s]."""


@dataclass(frozen=True, eq=False)
class TakeoffLanding(Reference):
    """`inner` flown between a take-off from the ground and a landing back onto it (both kept in the log).

    Timeline [s]: on the ground with the motors at idle for `ground_s` (`idle`), a min-jerk climb
    from the ground below the inner start to that start over `climb_s`, `inner` for `pattern_s`, a
    min-jerk descent to `sink_m` below the ground over `climb_s` (the vehicle touches down and the
    controller pushes it down), then the motors at idle again for `ground_s`.
    """

    inner: Reference
    pattern_s: float
    ground_s: float = GROUND_S
    climb_s: float = CLIMB_S
    sink_m: float = 0.1

    @property
    def duration_s(self) -> float:
        return 2.0 * (self.ground_s + self.climb_s) + self.pattern_s

    def idle(self, t_s: float) -> bool:
        """Whether the motors are at idle (on the ground before take-off or after landing) at `t_s`."""
        return t_s < self.ground_s or t_s > self.duration_s - self.ground_s

    def _sample(self, t: np.ndarray) -> TrajectorySample:
        start = np.asarray(self.inner.sample(0.0).position, dtype=float)
        end = np.asarray(self.inner.sample(self.pattern_s).position, dtype=float)
        climb = Waypoints(np.stack([start * np.array([1.0, 1.0, 0.0]), start]), hold_s=self.ground_s,
                          move_s=self.climb_s)
        sink = end * np.array([1.0, 1.0, 0.0]) - np.array([0.0, 0.0, self.sink_m])
        descent = Waypoints(np.stack([end, sink]), hold_s=0.0, move_s=self.climb_s)
        begin = self.ground_s + self.climb_s
        finish = begin + self.pattern_s
        pieces = (
            climb.sample(np.clip(t, 0.0, begin - 1e-9)),
            self.inner.sample(np.clip(t - begin, 0.0, self.pattern_s)),
            descent.sample(np.clip(t - finish, 0.0, self.climb_s - 1e-9)),
        )
        landed = t >= finish + self.climb_s  # on the ground after the descent: hold the sink point, at rest
        phase = np.where(t < begin, 0, np.where(t < finish, 1, 2))

        def pick(name: str) -> np.ndarray:
            values = [np.asarray(getattr(piece, name), dtype=float) for piece in pieces]
            trailing = (1,) * (values[0].ndim - t.ndim)  # vectors carry a last axis of 3
            out = np.choose(np.broadcast_to(phase.reshape(phase.shape + trailing), values[0].shape), values)
            after = landed.reshape(landed.shape + trailing)
            if name == "position":
                return np.where(after, sink, out)
            return out if name == "yaw" else np.where(after, 0.0, out)

        return TrajectorySample(position=pick("position"), velocity=pick("velocity"),
                                acceleration=pick("acceleration"), yaw=pick("yaw"), yaw_rate=pick("yaw_rate"),
                                jerk=pick("jerk"))



VALIDATION_RPT_EPS = 0.35
"""RPT tracking time constant for validation flights: the shipped eps = 0.2 goes unstable on NUSwarm
with 50 ms of command latency, and a real team would detune before flying such a vehicle."""


def validation_rpt_config() -> dict[str, Any]:
    """The shipped RPT config with eps = VALIDATION_RPT_EPS on both axis groups."""
    config = load_controller_config("rpt").model_dump()
    for group in ("xy", "z"):
        config[group]["eps"] = VALIDATION_RPT_EPS
    return config


def pattern_references(pattern: str, rng: np.random.Generator) -> list[Reference]:
    """The reference of each agent of a pattern (one, or two for 'stacked'), randomised a little."""
    jitter = rng.uniform(-0.2, 0.2, 3) * np.array([1.0, 1.0, 0.5])
    centre = np.array([0.0, 0.0, 1.2]) + jitter
    if pattern == "hover":
        return [Waypoints(centre + rng.uniform(-0.25, 0.25, (4, 3)), hold_s=3.0, move_s=2.0)]
    if pattern == "steps":
        points = centre + rng.uniform(-1.0, 1.0, (6, 3)) * np.array([1.0, 1.0, 0.5])
        return [Waypoints(points, hold_s=1.5, move_s=1.0)]
    if pattern.startswith("circle"):
        speed = {"circle_slow": 1.0, "circle_medium": 2.0, "circle_fast": 3.2}[pattern] * rng.uniform(0.9, 1.1)
        return [Circle(radius_m=1.3, centre=centre, speed_m_s=speed, ramp_time_s=2.0)]
    if pattern == "lemniscate":
        return [Lemniscate(amplitude_x_m=1.6, amplitude_y_m=0.8, period_s=rng.uniform(5.0, 7.0), centre=centre)]
    if pattern == "ground":
        low = rng.uniform(0.12, 0.16)
        points = np.array([[0, 0, low], [0.8, 0, low + 0.04], [0.8, 0.5, 0.3], [0, 0.5, 0.8], [-0.6, 0, 1.3],
                           [-0.6, -0.5, low + 0.02], [0.3, -0.4, 0.2], [0, 0, 0.5]], dtype=float)
        return [Waypoints(points + np.r_[jitter[:2], 0.0], hold_s=2.0, move_s=1.5)]
    if pattern == "stacked":
        upper = np.array([0.0, 0.0, 1.9]) + jitter
        lower_points = upper + np.array([[-1.2, 0, -0.7], [1.2, 0.1, -0.7], [0.0, 0.0, -0.5], [0.3, -1.0, -0.9],
                                         [0.0, 0.05, -0.8], [-0.8, 0.6, -0.6]])
        return [Waypoints(upper[None], hold_s=5.0), Waypoints(lower_points, hold_s=1.5, move_s=1.5)]
    raise ValueError(f"unknown pattern {pattern!r}; known: {', '.join(PATTERNS)}")


@dataclass(frozen=True)
class FlightJob:
    """One flight to simulate: a pattern, the effects switched on (None: nominal), an id, and whether the log
    starts and ends on the ground with take-off and landing kept in (`TakeoffLanding`)."""

    pattern: str
    effects: EffectsConfig | None = None
    flight_id: str = "flight"
    takeoff_landing: bool = False


_BATCH_SPACING_M = 200.0
"""Independent flights share one vectorized simulator, this far apart along x (no downwash crosstalk)."""


def fly(
    vehicle: VehicleConfig,
    jobs: Sequence[FlightJob],
    *,
    duration_s: float = 30.0,
    rng: np.random.Generator,
    control_rate_hz: float = 100.0,
    position_noise_m: float = 1e-3,
    attitude_noise_rad: float = 1.5e-3,
    controller: str = "rpt",
    controller_config: dict[str, Any] | None = None,
) -> list[list[FlightLog]]:
    """Fly every job in one vectorized simulation; returns, per job, one log per agent."""
    references: list[Reference] = []
    configs: list[VehicleConfig] = []
    owner: list[int] = []
    for j, job in enumerate(jobs):
        for reference in pattern_references(job.pattern, rng):
            if job.takeoff_landing:
                reference = TakeoffLanding(reference, pattern_s=duration_s - 2.0 * (GROUND_S + CLIMB_S),
                                           ground_s=GROUND_S, climb_s=CLIMB_S)
            references.append(reference)
            configs.append(vehicle.with_effects(job.effects or EffectsConfig()))
            owner.append(j)
    n = len(references)
    offset = np.zeros((n, 3))
    offset[:, 0] = _BATCH_SPACING_M * np.asarray(owner)
    start = np.stack([r.sample(0.0).position for r in references]) + offset
    state = QuadState.at_rest(start, rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)
    sim = Simulator(configs, rate_hz=500.0, seed=int(rng.integers(1 << 31)), initial_state=state)
    if controller_config is None and controller == "rpt":
        controller_config = validation_rpt_config()
    control = make_controller(controller, sim.params, controller_config)
    dt = 1.0 / control_rate_hz
    steps = round(sim.rate_hz / control_rate_hz)
    count = round(duration_s / dt)
    columns = {name: np.zeros((count, n, width)) for name, width in (("p", 3), ("q", 4), ("T", 1), ("sp", 10))}
    idle_thrust_n = IDLE_THRUST_FRACTION * vehicle.mass_kg * GRAVITY_M_S2
    idle = np.zeros(n, dtype=bool)

    def targets(_tick: int, time_s: float, _state: QuadState) -> TrajectorySample:
        idle[:] = [isinstance(r, TakeoffLanding) and r.idle(time_s) for r in references]
        samples = TrajectorySample.stack([r.sample(time_s) for r in references])
        return dataclasses.replace(samples, position=samples.position + offset)

    for tick in closed_loop(sim, _Idling(control, idle, idle_thrust_n), targets, ticks=count, control_dt_s=dt,
                            steps_per_control=steps):
        k, target = tick.index, tick.reference
        columns["p"][k] = tick.state.position - offset
        columns["q"][k] = tick.state.quaternion
        columns["T"][k, :, 0] = tick.command.thrust
        columns["sp"][k] = np.concatenate(
            [target.position - offset, target.velocity, target.acceleration, target.yaw[:, None]], axis=1
        )
    logs: list[list[FlightLog]] = [[] for _ in jobs]
    for i, j in enumerate(owner):
        job = jobs[j]
        logs[j].append(
            _log_of(columns, i, dt, position_noise_m, attitude_noise_rad, rng, vehicle, job.flight_id, job.pattern,
                    len(logs[j]))
        )
    return logs


@dataclass(frozen=True)
class _Idling:
    """A controller whose thrust is the idle thrust [N] for the agents marked `idle` (on the ground, motors idling)."""

    controller: Controller
    idle: np.ndarray
    idle_thrust_n: float

    def compute(self, state: QuadState, reference: TrajectorySample, dt: float) -> AttitudeTarget:
        command = self.controller.compute(state, reference, dt)
        if not self.idle.any():
            return command
        return dataclasses.replace(command, thrust=np.where(self.idle, self.idle_thrust_n, command.thrust))


def _log_of(
    columns: dict[str, np.ndarray],
    agent: int,
    dt: float,
    position_noise_m: float,
    attitude_noise_rad: float,
    rng: np.random.Generator,
    vehicle: VehicleConfig,
    flight_id: str,
    pattern: str,
    index: int,
) -> FlightLog:
    count = columns["p"].shape[0]
    position = columns["p"][:, agent] + rng.normal(0.0, position_noise_m, (count, 3))
    small = rng.normal(0.0, attitude_noise_rad / 2.0, (count, 3))
    wobble = quat_normalize(np.concatenate([np.ones((count, 1)), small], axis=1))
    quaternion = quat_normalize(quat_multiply(columns["q"][:, agent], wobble))
    return FlightLog(
        t=np.arange(count) * dt,
        position=position,
        quaternion=quaternion,
        thrust=columns["T"][:, agent, 0],
        reference=columns["sp"][:, agent],
        meta={"mass": vehicle.mass_kg, "vehicle": vehicle.name, "agent_id": f"{flight_id}-{index}",
              "flight": flight_id, "pattern": pattern},
        source=f"{flight_id}-agent{index}.csv",
    )


def random_effect(name: str, rng: np.random.Generator) -> dict[str, float]:
    """Random parameters of one effect in the range the validation uses (units as in EffectsConfig)."""
    sign = float(rng.choice([-1.0, 1.0]))
    if name == "rotor_drag":
        d = rng.uniform(0.2, 0.6)
        return {"dx": d, "dy": d * rng.uniform(0.9, 1.1), "dz": rng.uniform(0.0, 0.1)}
    if name == "quadratic_drag":
        return {"c": rng.uniform(0.04, 0.15)}
    if name == "thrust_scale":
        return {"k": 1.0 + sign * rng.uniform(0.04, 0.12)}
    if name == "motor_lag":
        return {"tau": rng.uniform(0.03, 0.08)}
    if name == "latency":
        return {"delay": rng.uniform(0.02, 0.08)}
    if name == "ground_effect":
        return {"rotor_radius": rng.uniform(0.1, 0.2)}
    if name == "wind":
        angle = rng.uniform(0, 2 * math.pi)
        magnitude = rng.uniform(0.2, 0.6)
        return {"ax": magnitude * math.cos(angle), "ay": magnitude * math.sin(angle), "az": rng.uniform(-0.1, 0.1)}
    if name == "battery_sag":
        return {"rate": rng.uniform(0.0015, 0.004)}
    if name == "downwash":
        return {"peak_acceleration_m_s2": rng.uniform(1.0, 3.0), "width_m": rng.uniform(0.15, 0.3),
                "decay_length_m": rng.uniform(0.5, 1.5)}
    raise ValueError(f"unknown effect {name!r}")


def effects_config(effects: dict[str, dict[str, float]]) -> EffectsConfig:
    """An EffectsConfig from {effect: {param: value}}."""
    return EffectsConfig.model_validate(effects)
