"""Multi-step open-loop position prediction: how far the model drifts when it replays the logged inputs.

From each start time t0 (every `START_SPACING_S`), the model integrates its own acceleration
(logged thrust command and measured attitude through the fitted effects) from the measured
position and estimated velocity, with no feedback, for a horizon H:
    p_hat(t0 + H) = p(t0) + v(t0) H + P(t0 + H) - P(t0) - V(t0) H,
V and P being the running first and second trapezoidal integrals of the model acceleration,
so every start and horizon is one vectorised difference. The error is |p_hat - p| [m].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.sim2real.data import FlightData
from gcs.sim2real.effects import model_acceleration

HORIZONS_S = (0.5, 1.0)
START_SPACING_S = 0.1


def _cumulative_trapezoid(values: np.ndarray, dt: float) -> np.ndarray:
    out = np.zeros_like(values)
    out[1:] = np.cumsum(0.5 * (values[1:] + values[:-1]) * dt, axis=0)
    return out


def prediction_errors(flight: FlightData, params: dict[str, float], horizon_s: float) -> np.ndarray:
    """Open-loop position errors [m] (S,) of one flight at one horizon, for all valid starts."""
    steps = round(horizon_s / flight.dt)
    half = flight.filter.window
    starts = np.arange(half, flight.t.shape[0] - half - steps, max(round(START_SPACING_S / flight.dt), 1))
    if starts.size == 0:
        return np.zeros(0)
    grounded_before = np.concatenate([[0], np.cumsum(flight.excluded)])  # no horizon may touch a non-flight sample
    clear = grounded_before[starts + steps + 1] - grounded_before[starts] == 0
    starts = starts[clear]
    acceleration = model_acceleration(flight, params)
    V = _cumulative_trapezoid(acceleration, flight.dt)
    P = _cumulative_trapezoid(V, flight.dt)
    ends = starts + steps
    predicted = (
        flight.position[starts]
        + flight.velocity[starts] * horizon_s
        + P[ends]
        - P[starts]
        - V[starts] * horizon_s
    )
    return np.linalg.norm(predicted - flight.position[ends], axis=1)


def prediction_rms(flights: Sequence[FlightData], params: dict[str, float], horizon_s: float) -> float:
    """RMS open-loop position error [m] over the flights at one horizon."""
    errors = np.concatenate([prediction_errors(f, params, horizon_s) for f in flights])
    return float(np.sqrt(np.mean(errors**2))) if errors.size else float("nan")
