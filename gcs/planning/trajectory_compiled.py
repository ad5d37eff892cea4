"""Compiled (numba) kernels of the back-end: evaluating padded quintics and building the minimum-jerk system.

`evaluate` (numpy, the reference; the tests compare both) gathers a (T, N, 6, 3) block of
coefficients and contracts it once per derivative, which costs far more than the arithmetic
for the sizes of a replan (one polynomial at a few hundred instants, or N polynomials at a
few dozen). This kernel finds each segment by bisection and evaluates the derivatives by
Horner's rule, with the same conventions: before the first knot an agent holds its start,
after its last knot its end, derivatives above the position are zero outside the segment.
Results agree with the reference to rounding (a different order of the same operations).

`minimum_jerk_system_kernel` fills the banded minimum-jerk system of
`gcs.planning.trajectory.minimum_jerk_from_state` in the storage LAPACK's gbsv takes (the
numpy build is a dozen fancy-index assignments per solve, which cost more than the solve).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gcs.control.references.polynomial import COEFFICIENTS, CONTINUOUS_DERIVATIVES, monomial_row

_MAX_DERIVATIVES = 4
_FALLING = np.array(
    [[float(np.prod(np.arange(k - n + 1, k + 1))) if n <= k else 0.0 for n in range(_MAX_DERIVATIVES)]
     for k in range(COEFFICIENTS)]
)  # fmt: skip
"""_FALLING[k, n] = k (k - 1) ... (k - n + 1): the n-th derivative factor of u^k."""


@njit(cache=True)
def evaluate_kernel(coefficients: np.ndarray, knots_s: np.ndarray, t: np.ndarray, derivatives: int) -> np.ndarray:
    """Derivatives 0..derivatives-1 of N padded polynomials at times t -> (derivatives, T, N, 3).

    Args as `gcs.planning.trajectory.evaluate`: coefficients (N, M, 6, 3) in normalised time,
    knots_s (N, M + 1) [s] ascending and padded with +inf, t (T,) [s]; derivatives <= 4.
    """
    agents, _, order, dims = coefficients.shape
    samples = t.shape[0]
    out = np.zeros((derivatives, samples, agents, dims))
    for agent in range(agents):
        finite = 0
        while finite < knots_s.shape[1] and np.isfinite(knots_s[agent, finite]):
            finite += 1
        last = finite - 2
        for s in range(samples):
            time_s = t[s]
            low, high = 0, finite  # count of knots <= time_s (the reference's sum), by bisection
            while low < high:
                middle = (low + high) >> 1
                if knots_s[agent, middle] <= time_s:
                    low = middle + 1
                else:
                    high = middle
            segment = min(max(low - 1, 0), last)
            start = knots_s[agent, segment]
            duration = knots_s[agent, segment + 1] - start
            u_raw = (time_s - start) / duration
            moving = u_raw >= 0.0 and u_raw <= 1.0
            u = min(max(u_raw, 0.0), 1.0)
            scale = 1.0
            for n in range(derivatives):
                if n > 0:
                    scale /= duration
                    if not moving:
                        continue
                for d in range(dims):
                    value = 0.0
                    for k in range(order - 1, n - 1, -1):
                        value = value * u + _FALLING[k, n] * coefficients[agent, segment, k, d]
                    out[n, s, agent, d] = value * scale
    return out


_ROWS = np.array([[monomial_row(u, n) for n in range(CONTINUOUS_DERIVATIVES + 1)] for u in (0.0, 1.0)])
"""_ROWS[u, n] = d^n/du^n (1, u, ..., u^5) at u = 0 or 1, shape (2, 5, 6)."""
BAND = 2 * COEFFICIENTS - 5
"""Half-bandwidth of the path-ordered minimum-jerk system [rows] (as `gcs.planning.trajectory`)."""


@njit(cache=True)
def minimum_jerk_system_kernel(
    waypoints: np.ndarray, durations_s: np.ndarray, start_velocity: np.ndarray, start_acceleration: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The banded system of `minimum_jerk_from_state` in LAPACK gbsv storage -> (ab (3 BAND + 1, 6M), b (6M, 3)).

    The same rows, in the same order, as the numpy build in `gcs.planning.trajectory`; row r,
    column c of the matrix is ab[2 BAND + r - c, c] (the top BAND rows are gbsv's LU workspace).
    """
    segments = durations_s.shape[0]
    size = COEFFICIENTS * segments
    ab = np.zeros((3 * BAND + 1, size))
    b = np.zeros((size, 3))
    diagonal = 2 * BAND
    for s in range(segments):
        row, first = 2 + COEFFICIENTS * s, COEFFICIENTS * s
        for k in range(COEFFICIENTS):
            ab[diagonal + row - (first + k), first + k] = _ROWS[0, 0, k]
            ab[diagonal + row + 1 - (first + k), first + k] = _ROWS[1, 0, k]
        for d in range(3):
            b[row, d] = waypoints[s, d]
            b[row + 1, d] = waypoints[s + 1, d]
        if s < segments - 1:
            for n in range(1, CONTINUOUS_DERIVATIVES + 1):
                row_n = 3 + n + COEFFICIENTS * s
                here, there = durations_s[s] ** n, durations_s[s + 1] ** n
                for k in range(COEFFICIENTS):
                    ab[diagonal + row_n - (first + k), first + k] = _ROWS[1, n, k] / here
                    column = first + COEFFICIENTS + k
                    ab[diagonal + row_n - column, column] = -_ROWS[0, n, k] / there
    first_duration, last_duration = durations_s[0], durations_s[segments - 1]
    last = size - COEFFICIENTS
    for k in range(COEFFICIENTS):
        ab[diagonal - k, k] = _ROWS[0, 1, k] / first_duration
        ab[diagonal + 1 - k, k] = _ROWS[0, 2, k] / first_duration**2
        ab[diagonal + size - 2 - (last + k), last + k] = _ROWS[1, 1, k] / last_duration
        ab[diagonal + size - 1 - (last + k), last + k] = _ROWS[1, 2, k] / last_duration**2
    for d in range(3):
        b[0, d] = start_velocity[d]
        b[1, d] = start_acceleration[d]
    return ab, b


@njit(cache=True)
def corridor_samples_kernel(
    points: np.ndarray,
    box_of_sample: np.ndarray,
    boxes_m: np.ndarray,
    clearance_m: np.ndarray,
    origin_m: np.ndarray,
    resolution_m: float,
    half_diagonal_m: float,
    slack_m: float,
    min_clearance_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The back-end's per-sample checks (`gcs.planning.backend.fit_in_corridor`) -> (in_corridor, surely_clear).

    Args:
        points: samples (S, 3) [m]; box_of_sample: (S,) the box of each sample's segment.
        boxes_m: corridor boxes (B, 2, 3) [m] (min corner, max corner).
        clearance_m: the grid's distance field (X, Y, Z) [m]; origin_m, resolution_m: its cell centres.
        half_diagonal_m, slack_m: the Lipschitz allowance and rounding slack of the clearance bound [m].
        min_clearance_m: required exact distance to obstacles [m].

    in_corridor: inside the own box (with 1e-9 m tolerance) or in any box (surface included), as
    the numpy checks. surely_clear: the grid's bound already proves the clearance (as
    `backend.clear_of_obstacles`); where False the caller computes the exact distance.
    """
    samples = points.shape[0]
    in_corridor = np.zeros(samples, dtype=np.bool_)
    surely_clear = np.zeros(samples, dtype=np.bool_)
    nx, ny, nz = clearance_m.shape
    for s in range(samples):
        own = box_of_sample[s]
        inside = True
        for d in range(3):
            if not (points[s, d] >= boxes_m[own, 0, d] - 1e-9 and points[s, d] <= boxes_m[own, 1, d] + 1e-9):
                inside = False
                break
        if not inside:
            for box in range(boxes_m.shape[0]):
                within = True
                for d in range(3):
                    if not (points[s, d] >= boxes_m[box, 0, d] and points[s, d] <= boxes_m[box, 1, d]):
                        within = False
                        break
                if within:
                    inside = True
                    break
        in_corridor[s] = inside
        i = int(np.rint((points[s, 0] - origin_m[0]) / resolution_m))
        j = int(np.rint((points[s, 1] - origin_m[1]) / resolution_m))
        k = int(np.rint((points[s, 2] - origin_m[2]) / resolution_m))
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz:
            surely_clear[s] = clearance_m[i, j, k] - half_diagonal_m - slack_m >= min_clearance_m
    return in_corridor, surely_clear
