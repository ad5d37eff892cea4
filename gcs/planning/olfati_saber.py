"""Olfati-Saber flocking with obstacle (beta) and rejoin (gamma) agents (DESIGN §4.1, EPFL-flock appendix).

All formulas are those of DESIGN §4.1 in the sigma-norm free form given there, with
c = (b - a) / (2 sqrt(ab)):

- psi(z)  = ((a+b)(sqrt(1 + (z - d + c)^2) - sqrt(1 + c^2)) + (a - b)(z - d)) / 2
- psi'(z) = (a+b)/2 (z - d + c) / sqrt(1 + (z - d + c)^2) + (a - b)/2     (zero at z = d)
- rho(s): 1 for s < delta; (1/2^k)(1 + cos(pi (s - delta)/(1 - delta)))^k for delta <= s < 1; 0 beyond,
  applied to a distance z as rho(z / r) (so "1 below delta r" as in §4.1);
- phi(z)  = rho'(z / r) psi(z) / r + rho(z / r) psi'(z), the z-derivative of rho(z / r) psi(z);
- acc_potential_i = sum_j phi(|p_ij|) p_ij / |p_ij| over the nearest `max_agents` neighbours within
  the perception radius (p_ij = p_j - p_i, so phi > 0 attracts);
- acc_migration_i = c_vm (v_migration n_target - v_i);
- beta agent at the closest obstacle surface point b_k of every obstacle within r0 (distance d_o):
  c_pm_obs rho(d_o / r0) phi(d_o - d) n, with n = (b_k - p_i)/d_o pointing at the obstacle (the
  beta agent plays the role of p_j, so the sign convention is the neighbours' one);
- gamma agent at g = b_k + lambda n_desired (n_desired the horizontal unit migration direction):
  phi(|g - p| - d) (g - p)/|g - p|.

Mapping to references (EPFL-flock sent PX4 velocity setpoints): at each update the total
acceleration a is clipped to `max_acceleration_m_s2`, the commanded velocity is
v_cmd = v + a dt (dt = time since the previous update), clipped to `max_speed_m_s`, with the
z component zeroed if `zero_z_velocity`. `sample(t)` returns position = p_update + v_cmd (t - t_update),
velocity = v_cmd, acceleration = a (z zeroed likewise), so the position controller tracks
the velocity command. Everything is vectorized over agents; neighbours come from a k-d tree.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator
from scipy.spatial import cKDTree

from gcs.planning.base import Planner, PlanningInput, PlanStatus, PlanUpdate
from gcs.planning.config import Fraction, NonNegativeFloat, PlannerConfig, PositiveFloat
from gcs.types import TrajectorySample
from gcs.virtual_world.goals import goal_rejection
from gcs.virtual_world.world import World

_TINY_M = 1e-9
"""Distances below this [m] count as zero (no direction defined)."""
_DEFAULT_DT_S = 0.1
"""Integration step of the first update, before a previous update time exists [s]."""


class OlfatiSaberConfig(PlannerConfig):
    """Parameters of DESIGN §4.1 (defaults: EPFL-flock Table 7) and the command limits."""

    planner: Literal["olfati_saber"] = "olfati_saber"
    perception_radius_m: PositiveFloat = 10.0
    max_agents: int = Field(default=10, ge=0)
    v_migration_m_s: NonNegativeFloat = 2.0
    c_vm: NonNegativeFloat = 5.0
    a: PositiveFloat = 1.0
    b: PositiveFloat = 5.0
    d_m: PositiveFloat = 2.0
    """Lattice spacing d [m]."""
    delta: Fraction = 0.2
    k: PositiveFloat = 1.0
    r_m: PositiveFloat = 10.0
    """Cut-off r of the neighbour bump rho [m]."""
    r0_m: PositiveFloat = 4.0
    """Obstacle range r0 [m]."""
    c_pm_obs: NonNegativeFloat = 10.0
    gamma: bool = True
    lambda_m: NonNegativeFloat = 1.0
    """Offset of the gamma agent from the beta agent along the migration direction [m]."""
    zero_z_velocity: bool = True
    bump_on: Literal["potential", "action"] = "potential"
    """Where the bump rho acts: "potential" = DESIGN §4.1 as written, phi = d/dz [rho(z/r) psi(z)];
    "action" = Olfati-Saber (2006) eq. 10 form, phi = rho(z/r) psi'(z), attractive on all of (d, r)."""
    max_speed_m_s: PositiveFloat = 6.0
    max_acceleration_m_s2: PositiveFloat = 8.0
    goal_tolerance_m: PositiveFloat = 1.0
    slowdown_radius_m: PositiveFloat = 3.0
    """Within this distance of its goal [m] an agent's migration speed falls linearly to zero."""

    @model_validator(mode="after")
    def _ordered(self) -> OlfatiSaberConfig:
        if self.a > self.b:
            raise ValueError(f"need 0 < a <= b (DESIGN §4.1), got a = {self.a}, b = {self.b}")
        return self


def bump(s: np.ndarray, delta: float, k: float) -> np.ndarray:
    """rho(s) of DESIGN §4.1 on the normalised distance s [-]."""
    s = np.asarray(s, dtype=float)
    x = (s - delta) / (1.0 - delta)
    middle = (0.5 * (1.0 + np.cos(np.pi * np.clip(x, 0.0, 1.0)))) ** k
    return np.where(s < delta, 1.0, np.where(s < 1.0, middle, 0.0))


def bump_derivative(s: np.ndarray, delta: float, k: float) -> np.ndarray:
    """d rho / d s [-]."""
    s = np.asarray(s, dtype=float)
    x = np.clip((s - delta) / (1.0 - delta), 0.0, 1.0)
    base = 0.5 * (1.0 + np.cos(np.pi * x))
    derivative = k * base ** (k - 1.0) * (-0.5 * np.pi * np.sin(np.pi * x)) / (1.0 - delta)
    return np.where((s >= delta) & (s < 1.0), derivative, 0.0)


class FlockingLaw:
    """psi, psi', phi of DESIGN §4.1 for one parameter set (a, b, d, delta, k, r)."""

    def __init__(
        self, a: float, b: float, d: float, delta: float, k: float, r: float, form: str = "design"
    ) -> None:
        self.a, self.b, self.d, self.delta, self.k, self.r = a, b, d, delta, k, r
        self.c = (b - a) / (2.0 * math.sqrt(a * b))
        self.form = form

    def psi(self, z: np.ndarray) -> np.ndarray:
        a, b, c, d = self.a, self.b, self.c, self.d
        return 0.5 * ((a + b) * (np.sqrt(1.0 + (z - d + c) ** 2) - math.sqrt(1.0 + c * c)) + (a - b) * (z - d))

    def psi_prime(self, z: np.ndarray) -> np.ndarray:
        a, b, c, d = self.a, self.b, self.c, self.d
        shifted = z - d + c
        return 0.5 * (a + b) * shifted / np.sqrt(1.0 + shifted**2) + 0.5 * (a - b)

    def phi(self, z: np.ndarray) -> np.ndarray:
        """phi(z) (see module doc), fused for speed: one cos/sin and one sqrt per element."""
        z = np.asarray(z, dtype=float)
        x = np.clip((z / self.r - self.delta) / (1.0 - self.delta), 0.0, 1.0)  # 0 below delta r, 1 beyond r
        angle = np.pi * x
        base = 0.5 * (1.0 + np.cos(angle))
        rho = base if self.k == 1.0 else base**self.k
        shifted = z - self.d + self.c
        root = np.sqrt(1.0 + shifted * shifted)
        a, b = self.a, self.b
        psi_prime = 0.5 * (a + b) * shifted / root + 0.5 * (a - b)
        if self.form == "action":
            return rho * psi_prime
        base_power = 1.0 if self.k == 1.0 else np.where(base > 0.0, base, 1.0) ** (self.k - 1.0)
        rho_prime = -self.k * base_power * 0.5 * np.pi * np.sin(angle) / (1.0 - self.delta)
        psi = 0.5 * ((a + b) * (root - math.sqrt(1.0 + self.c**2)) + (a - b) * (z - self.d))
        return rho_prime * psi / self.r + rho * psi_prime


def _unit(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors and norms of (..., 3) vectors; zero vectors stay zero."""
    norm = np.linalg.norm(vectors, axis=-1)
    return vectors / np.maximum(norm, _TINY_M)[..., None], norm


def _clip_norm(vectors: np.ndarray, limit: float) -> np.ndarray:
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors * np.minimum(1.0, limit / np.maximum(norm, _TINY_M))


class OlfatiSaberPlanner(Planner):
    """Reactive flocking of N agents towards their goals (DESIGN §4.1); see the module doc.

    Args:
        world: the virtual world (obstacles become beta agents).
        config: validated parameters.
        count: number of agents N.
        seed: unused (the law is deterministic).
    """

    name = "olfati_saber"

    def __init__(self, world: World, config: OlfatiSaberConfig, *, count: int, seed: int = 0) -> None:
        self.world = world
        self.config = config
        self.count = count
        form = "action" if config.bump_on == "action" else "design"
        self.law = FlockingLaw(config.a, config.b, config.d_m, config.delta, config.k, config.r_m, form)
        self._anchor = np.zeros((count, 3))
        self._velocity = np.zeros((count, 3))
        self._acceleration = np.zeros((count, 3))
        self._yaw = np.zeros(count)
        self._time_s: float | None = None
        self._goal = np.full((count, 3), np.nan)
        self._status = np.full(count, PlanStatus.IDLE, dtype=np.int64)
        self._messages = [""] * count
        self._obstacle_trees = []
        for obstacles, xy, reach in (
            (world.cylinders, world.cylinders.center_xy_m, world.cylinders.radius_m),
            (world.boxes, world.boxes.center_m[:, :2], np.linalg.norm(world.boxes.half_size_m[:, :2], axis=1)),
            (world.spheres, world.spheres.center_m[:, :2], world.spheres.radius_m),
        ):
            if obstacles.count:
                self._obstacle_trees.append((obstacles, cKDTree(xy), float(np.max(reach))))

    def neighbour_acceleration(self, position: np.ndarray) -> np.ndarray:
        """acc_potential (N, 3) [m/s^2] from the nearest `max_agents` neighbours within the perception radius."""
        c = self.config
        n = position.shape[0]
        k = min(c.max_agents + 1, n)
        if k <= 1:
            return np.zeros_like(position)
        distance, index = cKDTree(position).query(position, k=k)
        valid = (distance < c.perception_radius_m) & (index != np.arange(n)[:, None]) & (distance > _TINY_M)
        valid[:, -1] &= np.count_nonzero(valid[:, :-1], axis=1) < c.max_agents  # at most max_agents besides self
        z = np.where(valid, distance, 1.0)
        scale = np.where(valid, self.law.phi(z) / z, 0.0)  # phi(|p_ij|) / |p_ij|, (N, k)
        # sum_j scale_ij (p_j - p_i), without forming the (N, k, 3) offsets (index is in range even where invalid)
        return np.einsum("nk,nkd->nd", scale, position[index]) - scale.sum(axis=1)[:, None] * position

    def obstacle_acceleration(self, position: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """Beta (and gamma) agent terms (N, 3) [m/s^2] for every obstacle within r0.

        Args:
            position: agent positions (N, 3) [m].
            direction: horizontal unit migration directions n_desired (N, 3).
        """
        c = self.config
        total = np.zeros_like(position)
        agents_xy = cKDTree(position[:, :2])
        for obstacles, tree, reach in self._obstacle_trees:
            # Broad phase in x-y (k-d trees), then exact closest points for the candidate pairs only.
            pairs = tree.sparse_distance_matrix(agents_xy, c.r0_m + reach, output_type="ndarray")
            if pairs.size == 0:
                continue
            obstacle, agent = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
            beta = obstacles.closest_points(position[agent], obstacle)
            n, d_o = _unit(beta - position[agent])
            near = d_o < c.r0_m
            if not np.any(near):
                continue
            agent, beta, n, d_o = agent[near], beta[near], n[near], d_o[near]
            p = position[agent]
            gain = c.c_pm_obs * bump(d_o / c.r0_m, c.delta, c.k) * self.law.phi(d_o - c.d_m)
            contribution = gain[:, None] * n
            if c.gamma:
                g = beta + c.lambda_m * direction[agent]
                unit_g, distance_g = _unit(g - p)
                contribution = contribution + self.law.phi(distance_g - c.d_m)[:, None] * unit_g
            for axis in range(3):  # scatter-add per agent (bincount is several times faster than np.add.at)
                total[:, axis] += np.bincount(agent, contribution[:, axis], minlength=total.shape[0])
        return total

    def acceleration(self, position: np.ndarray, velocity: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Total flocking acceleration (N, 3) [m/s^2] before limits; NaN goals mean no migration."""
        c = self.config
        has_goal = np.all(np.isfinite(goal), axis=1)
        to_goal, distance = _unit(np.where(has_goal[:, None], goal - position, 0.0))
        speed = c.v_migration_m_s * np.clip(distance / c.slowdown_radius_m, 0.0, 1.0)
        migration = c.c_vm * (speed[:, None] * to_goal - velocity)
        horizontal = to_goal * np.array([1.0, 1.0, 0.0])
        direction, _ = _unit(horizontal)
        return (
            self.neighbour_acceleration(position)
            + migration
            + self.obstacle_acceleration(position, direction)
        )

    def update(self, inputs: PlanningInput) -> PlanUpdate:
        """One flocking step for all agents at once (vectorized)."""
        inputs.check_count(self.count)
        c = self.config
        t = float(inputs.time_s)
        dt = _DEFAULT_DT_S if self._time_s is None else max(t - self._time_s, 0.0)
        self._time_s = t
        controlled = inputs.controlled
        replanned = np.ones(self.count, dtype=bool)
        goal = np.asarray(inputs.goal, dtype=float).copy()
        changed = np.any(np.abs(np.nan_to_num(goal - self._goal, nan=1.0)) > 0.0, axis=1)
        for i in np.flatnonzero(changed & controlled & np.all(np.isfinite(goal), axis=1)).tolist():
            reason = goal_rejection(self.world, goal[i], float(inputs.radius[i]))
            self._status[i] = PlanStatus.REJECTED if reason else PlanStatus.TRACKING
            self._messages[i] = reason or ""
        self._goal = goal
        rejected = self._status == PlanStatus.REJECTED
        has_goal = np.all(np.isfinite(goal), axis=1)
        moving = controlled & has_goal & ~rejected
        acceleration = _clip_norm(self.acceleration(inputs.position, inputs.velocity, np.where(
            moving[:, None], goal, np.nan)), c.max_acceleration_m_s2)  # fmt: skip
        velocity = _clip_norm(inputs.velocity + acceleration * dt, c.max_speed_m_s)
        if c.zero_z_velocity:
            velocity[:, 2] = 0.0
            acceleration[:, 2] = 0.0
        hold = ~controlled | rejected
        velocity[hold] = 0.0
        acceleration[hold] = 0.0
        self._anchor = inputs.position.copy()
        self._velocity, self._acceleration = velocity, acceleration
        self._yaw = np.asarray(inputs.yaw, dtype=float).copy()
        reached = moving & (np.linalg.norm(inputs.position - goal, axis=1) <= c.goal_tolerance_m)
        self._status[moving] = np.where(reached[moving], PlanStatus.REACHED, PlanStatus.TRACKING)
        self._status[~controlled | (~has_goal & controlled)] = PlanStatus.IDLE
        for i in np.flatnonzero(~rejected).tolist():
            self._messages[i] = ""
        return PlanUpdate(status=self._status.copy(), messages=tuple(self._messages), replanned=replanned)

    def sample(self, time_s: float) -> TrajectorySample:
        """Velocity-command references integrated from the last update (see module doc)."""
        elapsed = 0.0 if self._time_s is None else max(time_s - self._time_s, 0.0)
        return TrajectorySample(
            position=self._anchor + self._velocity * elapsed,
            velocity=self._velocity.copy(),
            acceleration=self._acceleration.copy(),
            yaw=self._yaw.copy(),
        )

    def preview(self, agent: int, horizon_s: float = 5.0, points: int = 50) -> np.ndarray:
        """Straight-line extrapolation of the current velocity command (points, 3) [m]."""
        times = np.linspace(0.0, horizon_s, points)
        return self._anchor[agent] + times[:, None] * self._velocity[agent]
