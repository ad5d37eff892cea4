"""`Simulator`: the stateful wrapper that other components drive; the physics stays in pure functions.

Per physics step (default 500 Hz) a held command goes through the command latency (if any
agent has it), the extra collective-thrust lag (motor_lag effect), the PX4-like inner loop
and the rigid-body step. `step_rotor_speeds` goes straight to the rigid body: latency and
motor_lag act on inner-loop commands only. States handed out are the simulator's own
arrays: read them, and change the state only through `reset`. The simulator owns the clock
(`time_s`, advanced by `dt` per step: no wall clock) and a numpy Generator seeded at
construction for process noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.geometry import attitude_from_acceleration, quat_from_yaw, rotation_to_quat, yaw_from_quat
from gcs.sim_agents.dynamics import (
    CONTACT_TOLERANCE_M,
    LANDED_SPEED_M_S,
    PhysicsContext,
    ProcessNoise,
    physics_step,
)
from gcs.sim_agents.effects import EffectParams
from gcs.sim_agents.inner_loop import InnerLoopParams, InnerLoopState, inner_loop_step
from gcs.sim_agents.latency import DelayLine
from gcs.sim_agents.motors import clip_rotor_speeds
from gcs.types import GRAVITY_M_S2, AttitudeTarget, QuadState
from gcs.vehicle import VehicleConfig, VehicleParams

DEFAULT_SPACING_M = 1.0
"""Spacing of the default initial positions along world x [m]."""
# Packed command row of the delay line: thrust, quaternion (4), body rates (3), torque (3; NaN = none).
_COMMAND_WIDTH = 11


class Simulator:
    """N simulated quadrotors (identical or heterogeneous) stepped together.

    Args:
        vehicles: one config (then `count` agents) or one config per agent.
        count: number of agents when `vehicles` is a single config (default 1).
        rate_hz: physics (and inner-loop) rate [Hz].
        seed: seed of the generator used for process noise.
        initial_state: initial state; default: at rest on the ground, 1 m apart along x.
        ground_z_m: ground height [m; ENU z].
        apply_effects: use each config's `effects`; False simulates the nominal models.
        process_noise: optional white process noise (off by default).

    Attributes:
        params: stacked vehicle parameters.
        rate_hz: physics rate [Hz]; dt = 1 / rate_hz [s].
        time_s: simulated time since construction or the last `reset` [s].
    """

    def __init__(
        self,
        vehicles: VehicleConfig | Sequence[VehicleConfig],
        count: int | None = None,
        *,
        rate_hz: float = 500.0,
        seed: int = 0,
        initial_state: QuadState | None = None,
        ground_z_m: float = 0.0,
        apply_effects: bool = True,
        process_noise: ProcessNoise | None = None,
    ) -> None:
        if isinstance(vehicles, VehicleConfig):
            n = 1 if count is None else int(count)
            if n < 1:
                raise ValueError(f"count must be >= 1, got {count}")
            configs = [vehicles] * n
        else:
            configs = list(vehicles)
            if not configs:
                raise ValueError("need at least one vehicle config")
            if count is not None and count != len(configs):
                raise ValueError(f"count={count} but {len(configs)} vehicle configs were given")
        if not (np.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate_hz must be a positive number, got {rate_hz}")
        self.configs: tuple[VehicleConfig, ...] = tuple(configs)
        self.params: VehicleParams = VehicleParams.from_configs(configs)
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.ground_z_m = float(ground_z_m)
        self.effects = EffectParams.from_configs(configs, enabled=apply_effects)
        self.gains = InnerLoopParams.from_configs(configs, self.params)
        self.process_noise = process_noise
        self._context = PhysicsContext.build(self.params, self.effects, self.dt, self.ground_z_m)
        self._rng = np.random.default_rng(seed)
        self._delay = DelayLine(self.effects.latency, self.dt, _COMMAND_WIDTH)
        lag = self.effects.motor_lag
        self._thrust_lag_decay = np.where(lag > 0.0, np.exp(-self.dt / np.where(lag > 0.0, lag, 1.0)), 0.0)
        self._has_thrust_lag = bool(np.any(lag > 0.0))
        if initial_state is None:
            position = np.zeros((len(configs), 3))
            position[:, 0] = DEFAULT_SPACING_M * np.arange(len(configs))
            position[:, 2] = self.ground_z_m
            initial_state = QuadState.at_rest(position)
        self.reset(initial_state)

    @property
    def count(self) -> int:
        return self.params.count

    @property
    def state(self) -> QuadState:
        """Current state of all agents."""
        return self._state

    @property
    def landed(self) -> np.ndarray:
        """(N,) bool: on the ground, nearly still, thrust below weight."""
        return self._landed

    def reset(self, state: QuadState) -> None:
        """Restart from `state` at time 0 with empty controller memory, delay line and thrust lag."""
        n = self.count
        shapes = {"position": 3, "velocity": 3, "quaternion": 4, "body_rates": 3, "rotor_speeds": 4}
        arrays = {}
        for name, width in shapes.items():
            value = np.array(getattr(state, name), dtype=float, copy=True)
            if value.shape != (n, width):
                raise ValueError(f"state.{name} has shape {value.shape}; expected ({n}, {width}) for {n} agents")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"state.{name} has non-finite values")
            arrays[name] = value
        arrays["quaternion"] /= np.linalg.norm(arrays["quaternion"], axis=1, keepdims=True)
        arrays["rotor_speeds"] = clip_rotor_speeds(arrays["rotor_speeds"], self.params)
        self._state = QuadState(**arrays)
        self.time_s = 0.0
        self._loop = InnerLoopState.initial(self._state.body_rates)
        self._delay.reset()
        self._thrust_filtered = self.params.motor_constant * np.sum(self._state.rotor_speeds**2, axis=1)
        on_ground = self._state.position[:, 2] <= self.ground_z_m + CONTACT_TOLERANCE_M
        still = np.linalg.norm(self._state.velocity, axis=1) < LANDED_SPEED_M_S
        self._landed = on_ground & still & (self._thrust_filtered < self.params.mass * GRAVITY_M_S2)

    def hover_command(self) -> AttitudeTarget:
        """Thrust = weight, level attitude at each agent's current yaw, no rate feed-forward."""
        n = self.count
        return AttitudeTarget(
            thrust=self.params.mass * GRAVITY_M_S2,
            quaternion=quat_from_yaw(yaw_from_quat(self._state.quaternion)),
            body_rates=np.zeros((n, 3)),
            acceleration=np.zeros((n, 3)),
        )

    def step(self, command: AttitudeTarget, steps: int = 1) -> QuadState:
        """Hold `command` for `steps` physics steps (inner loop + physics each step); returns the new state."""
        packed = self._pack(command)
        held = None if self._delay.active or self._has_thrust_lag else self._unpack(packed)
        for _ in range(self._check_steps(steps)):
            if held is None:
                delayed = self._delay.push(packed) if self._delay.active else packed
                target = self._unpack(delayed)
            else:
                target = held
            rotor_command, self._loop = inner_loop_step(
                self._state.quaternion,
                self._state.body_rates,
                target,
                self._loop,
                self.dt,
                gains=self.gains,
                landed=self._landed,
            )
            self._advance(rotor_command)
        return self._state

    def step_acceleration(self, acceleration: np.ndarray, yaw_rad: np.ndarray, steps: int = 1) -> QuadState:
        """Fly an acceleration [m/s^2; ENU] (N, 3) and heading [rad] (N,) setpoint through the flatness map."""
        acceleration = np.asarray(acceleration, dtype=float)
        yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (self.count,))
        if acceleration.shape != (self.count, 3):
            raise ValueError(f"acceleration has shape {acceleration.shape}; expected ({self.count}, 3)")
        specific_thrust, rotation = attitude_from_acceleration(acceleration, yaw)
        command = AttitudeTarget(
            thrust=self.params.mass * specific_thrust,
            quaternion=rotation_to_quat(rotation),
            body_rates=np.zeros((self.count, 3)),
            acceleration=acceleration,
        )
        return self.step(command, steps)

    def step_rotor_speeds(self, rotor_speed_command: np.ndarray, steps: int = 1) -> QuadState:
        """Hold rotor speed commands [rad/s] (N, 4) for `steps` physics steps, bypassing the inner loop."""
        command = np.asarray(rotor_speed_command, dtype=float)
        if command.shape != (self.count, 4):
            raise ValueError(f"rotor_speed_command has shape {command.shape}; expected ({self.count}, 4)")
        for _ in range(self._check_steps(steps)):
            self._advance(command)
        self._loop = InnerLoopState(
            rate_integral=self._loop.rate_integral,
            previous_rates=self._state.body_rates,
            saturated_positive=self._loop.saturated_positive,
            saturated_negative=self._loop.saturated_negative,
        )
        return self._state

    def _advance(self, rotor_speed_command: np.ndarray) -> None:
        result = physics_step(
            self._state,
            rotor_speed_command,
            self._context,
            time_s=self.time_s,
            noise=self.process_noise,
            rng=self._rng if self.process_noise is not None else None,
        )
        self._state = result.state
        self._landed = result.landed
        self.time_s += self.dt

    @staticmethod
    def _check_steps(steps: int) -> int:
        if int(steps) != steps or steps < 0:
            raise ValueError(f"steps must be a whole number >= 0, got {steps}")
        return int(steps)

    def _pack(self, command: AttitudeTarget) -> np.ndarray:
        """Validate a command and pack it into one (N, 11) row block."""
        n = self.count
        packed = np.empty((n, _COMMAND_WIDTH))
        fields = (("thrust", 0, 1), ("quaternion", 1, 5), ("body_rates", 5, 8))
        for name, start, stop in fields:
            value = np.asarray(getattr(command, name), dtype=float)
            expected = (n,) if stop - start == 1 else (n, stop - start)
            try:
                value = np.broadcast_to(value, expected)
            except ValueError:
                raise ValueError(f"command.{name} has shape {value.shape}; expected {expected}") from None
            packed[:, start:stop] = value.reshape(n, stop - start)
        if not np.all(np.isfinite(packed[:, :8])):
            raise ValueError("command has non-finite thrust, quaternion or body rates")
        if np.any(np.linalg.norm(packed[:, 1:5], axis=1) < 1e-6):
            raise ValueError("command.quaternion has a zero row; it must be a unit quaternion")
        if command.torque is None:
            packed[:, 8:] = np.nan
        else:
            torque = np.asarray(command.torque, dtype=float)
            if torque.shape != (n, 3):
                raise ValueError(f"command.torque has shape {torque.shape}; expected ({n}, 3)")
            packed[:, 8:] = torque
        return packed

    def _unpack(self, packed: np.ndarray) -> AttitudeTarget:
        """An inner-loop command from a packed block, with the extra thrust lag applied."""
        thrust = packed[:, 0]
        if self._has_thrust_lag:
            # DESIGN §7 motor lag: exact first-order lag of the collective thrust command.
            self._thrust_filtered = thrust + (self._thrust_filtered - thrust) * self._thrust_lag_decay
            thrust = self._thrust_filtered
        torque = packed[:, 8:]
        has_torque = ~np.isnan(torque[:, 0])
        return AttitudeTarget(
            thrust=thrust,
            quaternion=packed[:, 1:5],
            body_rates=packed[:, 5:8],
            acceleration=np.zeros((self.count, 3)),
            torque=torque if has_torque.any() else None,
        )
