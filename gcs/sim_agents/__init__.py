"""Vectorized quadrotor simulator: rigid body, motors, rotor aerodynamics, effects, PX4-like inner loop.

`Simulator` is the stateful entry point; the physics is in pure functions over (N, ...) arrays:
  - dynamics.py: `physics_step` (Gestelt section III rigid body, semi-implicit Euler, ground contact);
  - motors.py: first-order rotor lag with spin-up/spin-down time constants, exact discretisation;
  - aerodynamics.py: Gazebo motor-plugin thrust loss, rotor drag and rolling moment (Gestelt eq. 10-13);
  - effects.py: DESIGN §7 effects as per-agent arrays (neutral when off); latency.py: the delay line;
  - inner_loop.py + mixer.py: PX4-like attitude P / rate PID and desaturating mixer.
Constants that the hot path needs (`PhysicsContext`, `InnerLoopParams`) are built once per
simulator; the per-step code works on (N,) columns and sums rotors by matrix-vector products,
which is where numpy is fast for these small trailing dimensions.
"""

from gcs.sim_agents.dynamics import PhysicsContext, ProcessNoise, StepResult, physics_step
from gcs.sim_agents.effects import EffectParams
from gcs.sim_agents.inner_loop import InnerLoopParams, InnerLoopState, inner_loop_step
from gcs.sim_agents.simulator import Simulator

__all__ = [
    "EffectParams",
    "InnerLoopParams",
    "InnerLoopState",
    "PhysicsContext",
    "ProcessNoise",
    "Simulator",
    "StepResult",
    "inner_loop_step",
    "physics_step",
]
