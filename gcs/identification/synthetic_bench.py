"""Synthetic thrust-stand data with known constants and realistic noise (for tests, docs and demos).

A staircase of commanded rotor speeds, each level held `hold_s`, sampled at `rate_hz` like a
thrust stand's logger: the rotor follows each step with the first-order lag of the simulator
(separate spin-up and spin-down time constants); thrust and torque follow the speed
instantaneously (quasi-static aerodynamics), current follows I = a + b (w / w_ref)^p. The
random generator is injected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.identification.bench_data import BenchData

DEFAULT_THRUST_NOISE_FRACTION = 0.015
"""1.5% multiplicative thrust noise (load-cell noise and vibration)."""
DEFAULT_TORQUE_NOISE_N_M = 0.5e-3
"""0.5 mN m additive torque noise."""
DEFAULT_CURRENT_NOISE_A = 0.02
DEFAULT_SPEED_NOISE_RAD_S = 5.0
"""Optical tachometer noise [rad/s]."""


@dataclass(frozen=True)
class MotorTruth:
    """Ground truth of a synthetic motor + propeller (units as in RotorConfig)."""

    motor_constant: float
    moment_constant_m: float
    time_constant_up_s: float
    time_constant_down_s: float
    current_offset_a: float
    current_gain_a: float
    current_power: float
    current_reference_rad_s: float
    max_sweep_speed_rad_s: float

    def current(self, speed_rad_s: np.ndarray) -> np.ndarray:
        ratio = speed_rad_s / self.current_reference_rad_s
        return self.current_offset_a + self.current_gain_a * ratio**self.current_power

    def speed_at_current(self, current_a: float) -> float:
        ratio = (current_a - self.current_offset_a) / self.current_gain_a
        return self.current_reference_rad_s * ratio ** (1.0 / self.current_power)


NUSWARM_MOTOR = MotorTruth(
    motor_constant=2.9265e-7, moment_constant_m=0.016178, time_constant_up_s=0.0125, time_constant_down_s=0.025,
    current_offset_a=0.25, current_gain_a=4.75, current_power=2.8, current_reference_rad_s=2700.0,
    max_sweep_speed_rad_s=2900.0,
)
"""Gestelt Table II constants; the current curve is made up so that 5 A falls at 2700 rad/s."""

MADE_UP_MOTOR = MotorTruth(
    motor_constant=1.3e-6, moment_constant_m=0.031, time_constant_up_s=0.035, time_constant_down_s=0.06,
    current_offset_a=0.6, current_gain_a=10.0, current_power=2.5, current_reference_rad_s=1500.0,
    max_sweep_speed_rad_s=1650.0,
)
"""A larger made-up motor: 12 A continuous falls at 1581 rad/s."""


def staircase_levels(truth: MotorTruth, levels: int) -> np.ndarray:
    """Commanded speeds [rad/s]: up from 15% to 100% of the sweep, then back down interleaved."""
    up = np.linspace(0.15, 1.0, levels) * truth.max_sweep_speed_rad_s
    down = up[-2::-2]
    return np.concatenate([up, down])


def synthetic_bench(
    truth: MotorTruth,
    rng: np.random.Generator,
    *,
    levels: int = 20,
    hold_s: float = 0.4,
    rate_hz: float = 1000.0,
    thrust_noise_fraction: float = DEFAULT_THRUST_NOISE_FRACTION,
    torque_noise_n_m: float = DEFAULT_TORQUE_NOISE_N_M,
    current_noise_a: float = DEFAULT_CURRENT_NOISE_A,
    speed_noise_rad_s: float = DEFAULT_SPEED_NOISE_RAD_S,
    with_time: bool = True,
    with_current: bool = True,
) -> BenchData:
    """Bench samples of `truth` (see the module docstring); `with_time=False` keeps only settled samples."""
    commands = staircase_levels(truth, levels)
    per_level = max(2, round(hold_s * rate_hz))
    dt = 1.0 / rate_hz
    count = commands.shape[0] * per_level
    command = np.repeat(commands, per_level)
    speed = np.empty(count)
    omega = commands[0]
    for k in range(count):
        tau = truth.time_constant_up_s if command[k] > omega else truth.time_constant_down_s
        omega = command[k] + (omega - command[k]) * math.exp(-dt / tau)  # exact first-order step
        speed[k] = omega
    measured_speed = speed + rng.normal(0.0, speed_noise_rad_s, count)
    thrust = truth.motor_constant * speed**2 * (1.0 + rng.normal(0.0, thrust_noise_fraction, count))
    torque = truth.moment_constant_m * truth.motor_constant * speed**2 + rng.normal(0.0, torque_noise_n_m, count)
    current = truth.current(speed) + rng.normal(0.0, current_noise_a, count) if with_current else None
    if not with_time:
        settled = np.tile(np.arange(per_level) >= per_level // 2, commands.shape[0])
        keep = settled & (np.arange(count) % max(1, per_level // 10) == 0)
        return BenchData(measured_speed[keep], thrust[keep], torque[keep],
                         None if current is None else current[keep], source="synthetic")
    return BenchData(measured_speed, thrust, torque, current, np.arange(count) * dt, command, source="synthetic")
