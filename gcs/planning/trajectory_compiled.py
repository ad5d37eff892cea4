"""Compiled (numba) evaluation of padded piecewise quintics: `gcs.planning.trajectory.evaluate` without numpy overhead.

`evaluate` (numpy, the reference; the tests compare both) gathers a (T, N, 6, 3) block of
coefficients and contracts it once per derivative, which costs far more than the arithmetic
for the sizes of a replan (one polynomial at a few hundred instants, or N polynomials at a
few dozen). This kernel finds each segment by bisection and evaluates the derivatives by
Horner's rule, with the same conventions: before the first knot an agent holds its start,
after its last knot its end, derivatives above the position are zero outside the segment.
Results agree with the reference to rounding (a different order of the same operations).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gcs.control.references.polynomial import COEFFICIENTS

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
