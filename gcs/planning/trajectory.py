"""Minimum-jerk piecewise polynomials from a moving start state, and a bank of them for N agents.

The same quintic formulation as `gcs.control.references.polynomial` (minimising ∫|jerk|^2
gives quintic segments, C^4 at free interior knots, normalised time u in [0, 1] per
segment), whose row helper is reused here; the difference is the boundary: the start has
the agent's current velocity and acceleration (a replan must continue the reference it
replaces without a jump), the end is at rest at the goal.

`TrajectoryBank` keeps one such polynomial per agent in padded arrays (N, M_max, 6, 3), so
the references of all agents at a time come out of one evaluation. `evaluate` is the numpy
reference; `Polynomial` and `TrajectoryBank` use `evaluate_fast`, its compiled twin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import get_lapack_funcs, solve_banded

from gcs.control.references.polynomial import COEFFICIENTS, CONTINUOUS_DERIVATIVES, monomial_row
from gcs.types import TrajectorySample

_ROWS = {(u, n): monomial_row(u, n) for u in (0.0, 1.0) for n in range(CONTINUOUS_DERIVATIVES + 1)}


_BAND = 2 * COEFFICIENTS - 5
"""Half-bandwidth of the path-ordered minimum-jerk system [rows] (7: continuity rows reach one segment back)."""


def minimum_jerk_from_state(
    waypoints: np.ndarray, durations_s: np.ndarray, start_velocity: np.ndarray, start_acceleration: np.ndarray
) -> np.ndarray:
    """Quintic coefficients in normalised time, shape (M, 6, 3).

    Args:
        waypoints: [m; ENU] (M + 1, 3); the first is the start position, the last the goal.
        durations_s: segment durations T_i > 0 [s] (M,).
        start_velocity: [m/s] (3,) at the first waypoint.
        start_acceleration: [m/s^2] (3,) at the first waypoint. The end is at rest.

    The constraint rows are ordered along the path (start derivatives; per segment its two
    positions, then the four continuity rows to the next; end derivatives), so the (6M, 6M)
    system is banded (half-bandwidth `_BAND`) and is built and solved as such: O(M) instead
    of the O(M^3) dense solve, which dominated replans with long paths.
    """
    segments = durations_s.shape[0]
    size = COEFFICIENTS * segments
    banded = np.zeros((2 * _BAND + 1, size))
    b = np.zeros((size, 3))
    k = np.arange(COEFFICIENTS)

    def put(rows: np.ndarray, first_columns: np.ndarray, values: np.ndarray) -> None:
        """A[rows[r], first_columns[r] + k] = values[r, k] in LAPACK band storage."""
        columns = first_columns[:, None] + k[None, :]
        banded[_BAND + rows[:, None] - columns, columns] = values

    segment = np.arange(segments)
    block = COEFFICIENTS * segment
    position_rows = 2 + COEFFICIENTS * segment
    put(position_rows, block, np.broadcast_to(_ROWS[0.0, 0], (segments, COEFFICIENTS)))
    put(position_rows + 1, block, np.broadcast_to(_ROWS[1.0, 0], (segments, COEFFICIENTS)))
    b[position_rows], b[position_rows + 1] = waypoints[:-1], waypoints[1:]
    inner = segment[:-1]
    for n in range(1, CONTINUOUS_DERIVATIVES + 1):
        rows = 3 + n + COEFFICIENTS * inner
        put(rows, block[:-1], _ROWS[1.0, n][None, :] / durations_s[:-1, None] ** n)
        put(rows, block[1:], -_ROWS[0.0, n][None, :] / durations_s[1:, None] ** n)
    T0, TM = durations_s[0], durations_s[-1]
    put(np.array([0, 1]), np.array([0, 0]), np.stack([_ROWS[0.0, 1] / T0, _ROWS[0.0, 2] / T0**2]))
    b[0], b[1] = start_velocity, start_acceleration
    last = np.full(2, size - COEFFICIENTS)
    put(np.array([size - 2, size - 1]), last, np.stack([_ROWS[1.0, 1] / TM, _ROWS[1.0, 2] / TM**2]))
    solution = solve_banded((_BAND, _BAND), banded, b, check_finite=False)
    return solution.reshape(segments, COEFFICIENTS, 3)


def minimum_jerk_fast(
    waypoints: np.ndarray, durations_s: np.ndarray, start_velocity: np.ndarray, start_acceleration: np.ndarray
) -> np.ndarray:
    """`minimum_jerk_from_state` with the banded system built compiled and solved by LAPACK gbsv directly
    (the solver `solve_banded` calls, without its checks); same arguments and result (M, 6, 3)."""
    from gcs.planning.trajectory_compiled import BAND, minimum_jerk_system_kernel

    ab, b = minimum_jerk_system_kernel(
        np.ascontiguousarray(waypoints, dtype=float), np.ascontiguousarray(durations_s, dtype=float),
        np.ascontiguousarray(start_velocity, dtype=float), np.ascontiguousarray(start_acceleration, dtype=float),
    )  # fmt: skip
    _, _, solution, info = _GBSV(BAND, BAND, ab, b, overwrite_ab=True, overwrite_b=True)
    if info > 0:
        raise np.linalg.LinAlgError("singular minimum-jerk system (a zero segment duration?)")
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of the LAPACK banded solver")
    return np.asarray(solution).reshape(durations_s.shape[0], COEFFICIENTS, 3)


_GBSV = get_lapack_funcs("gbsv", dtype=np.float64)


def trapezoid_durations(lengths_m: np.ndarray, max_speed_m_s: float, max_acceleration_m_s2: float) -> np.ndarray:
    """Rest-to-rest time [s] of each straight piece under speed and acceleration limits (M,) -> (M,)."""
    v, a = max_speed_m_s, max_acceleration_m_s2
    cruise = lengths_m >= v * v / a
    return np.where(cruise, lengths_m / v + v / a, 2.0 * np.sqrt(np.maximum(lengths_m, 0.0) / a))


def evaluate(
    coefficients: np.ndarray, knots_s: np.ndarray, t: np.ndarray, derivatives: int = 4
) -> list[np.ndarray]:
    """Derivatives 0..derivatives-1 of N padded polynomials at times t.

    Args:
        coefficients: (N, M, 6, 3) normalised-time coefficients; unused segments are ignored.
        knots_s: (N, M + 1) absolute knot times [s], padded with +inf after each agent's end.
        t: times [s], shape (T,) (shared by all agents) -> outputs (T, N, 3).
        derivatives: how many of position, velocity, acceleration, jerk to return.

    Before the first knot an agent holds its start, after its last knot its end (zero derivatives).
    """
    n_agents = coefficients.shape[0]
    last = np.sum(np.isfinite(knots_s), axis=1) - 2  # index of each agent's final segment, (N,)
    seg = np.sum(knots_s[None, :, :] <= t[:, None, None], axis=2) - 1  # (T, N)
    seg = np.clip(seg, 0, last[None, :])
    agent = np.broadcast_to(np.arange(n_agents), seg.shape)
    start = knots_s[agent, seg]
    duration = knots_s[agent, seg + 1] - start
    u_raw = (t[:, None] - start) / duration
    moving = (u_raw >= 0.0) & (u_raw <= 1.0)
    u = np.clip(u_raw, 0.0, 1.0)
    coeff = coefficients[agent, seg]  # (T, N, 6, 3)
    powers = np.arange(COEFFICIENTS)
    out = []
    for n in range(derivatives):
        factor = np.array([_falling(int(k), n) for k in powers])
        exponent = np.maximum(powers - n, 0)
        basis = factor * u[..., None] ** exponent  # (T, N, 6)
        value = np.einsum("tnk,tnkd->tnd", basis, coeff) / duration[..., None] ** n
        out.append(value if n == 0 else np.where(moving[..., None], value, 0.0))
    return out


def evaluate_fast(
    coefficients: np.ndarray, knots_s: np.ndarray, t: np.ndarray, derivatives: int = 4
) -> list[np.ndarray]:
    """`evaluate` by the compiled kernel (`gcs.planning.trajectory_compiled`): same arguments and results
    (to rounding), without the numpy overhead that dominated the back-end and the conflict checks."""
    from gcs.planning.trajectory_compiled import evaluate_kernel  # numba loads only where planning runs

    out = evaluate_kernel(
        np.ascontiguousarray(coefficients, dtype=float),
        np.ascontiguousarray(knots_s, dtype=float),
        np.ascontiguousarray(np.atleast_1d(t), dtype=float),
        int(derivatives),
    )
    return list(out)


def _falling(k: int, n: int) -> float:
    """k (k - 1) ... (k - n + 1): the n-th derivative factor of u^k (0 when n > k)."""
    if n > k:
        return 0.0
    result = 1.0
    for i in range(n):
        result *= k - i
    return result


@dataclass(frozen=True, slots=True)
class Polynomial:
    """One agent's piecewise quintic: coefficients (M, 6, 3) and absolute knot times (M + 1,) [s]."""

    coefficients: np.ndarray
    knots_s: np.ndarray

    @staticmethod
    def hold(position: np.ndarray, time_s: float) -> Polynomial:
        """A one-segment polynomial resting at `position` (3,) [m] from `time_s` on."""
        coefficients = np.zeros((1, COEFFICIENTS, 3))
        coefficients[0, 0] = position
        return Polynomial(coefficients, np.array([time_s, time_s + 1.0]))

    @property
    def end_time_s(self) -> float:
        return float(self.knots_s[-1])

    def sample(self, t: np.ndarray) -> list[np.ndarray]:
        """Position, velocity, acceleration, jerk at times t (T,) -> four (T, 3) arrays."""
        return [v[:, 0] for v in evaluate_fast(self.coefficients[None], self.knots_s[None], np.asarray(t, dtype=float))]


class TrajectoryBank:
    """The latest broadcast trajectory of each of N agents, padded for vectorized sampling."""

    def __init__(self, positions: np.ndarray, time_s: float = 0.0) -> None:
        n = positions.shape[0]
        self._coefficients = np.zeros((n, 1, COEFFICIENTS, 3))
        self._coefficients[:, 0, 0] = positions
        self._knots = np.full((n, 2), np.inf)
        self._knots[:, 0], self._knots[:, 1] = time_s, time_s + 1.0
        self.yaw = np.zeros(n)

    @property
    def count(self) -> int:
        return int(self._coefficients.shape[0])

    def set(self, agent: int, polynomial: Polynomial) -> None:
        """Replace one agent's trajectory."""
        m = polynomial.coefficients.shape[0]
        if m > self._coefficients.shape[1]:
            grow = m - self._coefficients.shape[1]
            self._coefficients = np.pad(self._coefficients, ((0, 0), (0, grow), (0, 0), (0, 0)))
            self._knots = np.pad(self._knots, ((0, 0), (0, grow)), constant_values=np.inf)
        self._coefficients[agent] = 0.0
        self._coefficients[agent, :m] = polynomial.coefficients
        self._knots[agent] = np.inf
        self._knots[agent, : m + 1] = polynomial.knots_s

    def end_time_s(self) -> np.ndarray:
        """Each agent's last knot time [s], (N,)."""
        last = np.sum(np.isfinite(self._knots), axis=1) - 1
        return self._knots[np.arange(self.count), last]

    def positions(self, t: np.ndarray) -> np.ndarray:
        """Planned positions [m] of all agents at times t (T,) -> (T, N, 3)."""
        return evaluate_fast(self._coefficients, self._knots, np.asarray(t, dtype=float), derivatives=1)[0]

    def sample(self, time_s: float) -> TrajectorySample:
        """References of all agents at one time, arrays (N, 3) and (N,)."""
        p, v, a, j = (x[0] for x in evaluate_fast(self._coefficients, self._knots, np.array([time_s])))
        return TrajectorySample(position=p, velocity=v, acceleration=a, yaw=self.yaw.copy(), jerk=j)

    def sample_times(self, t: np.ndarray) -> TrajectorySample:
        """References of all agents at times t (T,) [s], arrays (T, N, 3) and (T, N), one evaluation."""
        t = np.asarray(t, dtype=float)
        p, v, a, j = evaluate_fast(self._coefficients, self._knots, t)
        yaw = np.broadcast_to(self.yaw, (t.shape[0], self.count)).copy()
        return TrajectorySample(position=p, velocity=v, acceleration=a, yaw=yaw, jerk=j)

    def polynomial(self, agent: int) -> Polynomial:
        m = int(np.sum(np.isfinite(self._knots[agent]))) - 1
        return Polynomial(self._coefficients[agent, :m].copy(), self._knots[agent, : m + 1].copy())
