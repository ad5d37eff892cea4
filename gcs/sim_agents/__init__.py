"""Vectorized quadrotor simulator: rigid body, motors, rotor aerodynamics, effects, PX4-like inner loop.

`Simulator` is the stateful entry point; the physics is in pure functions over (N, ...) arrays
(`dynamics.physics_step`, `inner_loop.inner_loop_step`, `aerodynamics.rotor_wrench`, ...).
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
