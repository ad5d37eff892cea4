"""Simulated agents behind the backend interface: the vectorized simulator of `gcs.sim_agents`.

Per physics step the held attitude targets go through the simulator's PX4-like inner
loop (`inner_loop_step`); rows whose motors are off get zero rotor-speed commands, so a
mixed swarm (some flying, some in emergency stop) still steps in one vectorized call.
The command latency and extra thrust-lag effects of `Simulator.step` are not applied on
this path (the shipped vehicles have none); everything else (motor lag, rotor drag,
effects, ground contact) is the simulator's.

`motors_off` may come from another thread (the e-stop fast lane) while the server loop
runs `advance` or `send_setpoints`: the motor flags change under a lock, and `advance`
reads them again before every step, so the rotors stop from the next physics step on.
"""

from __future__ import annotations

import threading

import numpy as np

from gcs.agents.backend import AgentBackend, MotorMode, Telemetry
from gcs.geometry import quat_from_yaw, yaw_from_quat
from gcs.sim_agents import InnerLoopState, Simulator, inner_loop_step
from gcs.types import AttitudeTarget, QuadState, TrajectorySample

# The inner loop's signature is settling (vehicle params moved into its gains); pass them only where taken.

ON_GROUND_TOLERANCE_M = 0.02
"""An agent within this height of the ground [m] counts as on the ground."""


class SimulatedBackend(AgentBackend):
    """Agents flown by one `Simulator` (all simulated agents share it, physical stand-ins included).

    Args:
        simulator: the simulator; its time advances only through `advance`.
        name: backend name shown in agent descriptions.
    """

    simulated = True

    def __init__(self, simulator: Simulator, name: str = "sim") -> None:
        self.name = name
        self.simulator = simulator
        n = simulator.count
        self._mode = np.full(n, MotorMode.OFF, dtype=np.int8)
        self._armed = np.zeros(n, dtype=bool)
        self._motors_off_at = np.full(n, np.nan)
        self._command = self._idle_command()
        self._loop = InnerLoopState.initial(simulator.state.body_rates)
        self._zero_rotors = np.zeros((n, 4))
        self._lock = threading.Lock()
        """Guards the motor flags (_armed, _mode, _motors_off_at) against a motors_off from another thread."""

    @property
    def count(self) -> int:
        return self.simulator.count

    def _idle_command(self) -> AttitudeTarget:
        n = self.simulator.count
        return AttitudeTarget(
            thrust=np.zeros(n),
            quaternion=quat_from_yaw(yaw_from_quat(self.simulator.state.quaternion)),
            body_rates=np.zeros((n, 3)),
            acceleration=np.zeros((n, 3)),
        )

    def state(self) -> QuadState:
        return self.simulator.state

    def telemetry(self) -> Telemetry:
        state = self.simulator.state
        on_ground = state.position[:, 2] <= self.simulator.ground_z_m + ON_GROUND_TOLERANCE_M
        with self._lock:  # the two motor fields from the same e-stop
            motors_off, motors_off_at = self._mode == MotorMode.OFF, self._motors_off_at.copy()
        return Telemetry(
            state=state,
            on_ground=on_ground,
            link_ok=np.ones(self.count, dtype=bool),
            motors_off=motors_off,
            motors_off_at_s=motors_off_at,
        )

    def send_setpoints(self, attitude: AttitudeTarget, reference: TrajectorySample, mode: np.ndarray) -> None:
        with self._lock:  # an e-stop clears _armed: whichever comes first, its agents end up OFF
            mode = np.where(self._armed, mode, MotorMode.OFF).astype(np.int8)
            idle = mode == MotorMode.IDLE
            if idle.any():
                level = quat_from_yaw(yaw_from_quat(self.simulator.state.quaternion))
                attitude = AttitudeTarget(
                    thrust=np.where(idle, 0.0, attitude.thrust),
                    quaternion=np.where(idle[:, None], level, attitude.quaternion),
                    body_rates=np.where(idle[:, None], 0.0, attitude.body_rates),
                    acceleration=attitude.acceleration,
                    torque=attitude.torque,
                )
            self._command = attitude
            self._mode = mode

    def arm(self, mask: np.ndarray) -> None:
        with self._lock:
            self._armed = self._armed | mask
            self._mode = np.where(mask, MotorMode.IDLE, self._mode).astype(np.int8)

    def disarm(self, mask: np.ndarray) -> None:
        with self._lock:
            self._armed = self._armed & ~mask
            self._mode = np.where(mask, MotorMode.OFF, self._mode).astype(np.int8)

    def motors_off(self, mask: np.ndarray, at_s: float) -> None:
        with self._lock:
            self._armed = self._armed & ~mask
            self._mode = np.where(mask, MotorMode.OFF, self._mode).astype(np.int8)
            self._motors_off_at = np.where(mask, at_s, self._motors_off_at)

    def advance(self, steps: int) -> None:
        sim = self.simulator
        off = self._mode == MotorMode.OFF
        if off.all():
            sim.step_rotor_speeds(self._zero_rotors, steps)
            self._loop = InnerLoopState.initial(sim.state.body_rates)
            return
        for step in range(steps):
            if step:  # an e-stop from another thread lands between steps
                off = self._mode == MotorMode.OFF
            state = sim.state
            rotor_command, self._loop = inner_loop_step(
                state.quaternion,
                state.body_rates,
                self._command,
                self._loop,
                sim.dt,
                gains=sim.gains,
                landed=sim.landed,
            )
            if off.any():
                rotor_command[off] = 0.0
            sim.step_rotor_speeds(rotor_command, 1)
