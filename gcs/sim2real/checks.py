"""Checks that need the effect library: which attitude convention the log uses, and robust weights.

**Attitude convention, decided on the data.** A wrong quaternion convention (x, y, z, w order,
world->body, NED/FRD) cannot be told from physics by a fixed threshold on the lean: a steady
wind leans a hovering vehicle 20-30 deg with no motion, strong drag tilts a fast one, both
exactly what the tool exists to find. Instead the log's quaternions are read in each candidate
convention and the *saturated* model, the nominal thrust and tilt plus every effect of the
library at once (linear coefficients fitted jointly, the searched ones through a reference-size
probe signal, see `saturated_fit`), is fitted to the measured acceleration under each reading.
The right convention explains the motion best. The log is refused only when another reading is
clearly better: it leaves at most `CLEARLY_BETTER_RSS_RATIO` of the residual sum of squares of
the documented reading *and* explains at least `MIN_EXPLAINED_SHARE` of the measured
acceleration's variation (a reading that "wins" by explaining nothing, in gusts that the
vehicle rejects by tilting, is no evidence). A reading that is better but not clearly so is a
warning (when it leaves less than `NOTEWORTHY_RSS_RATIO` of the residual); the analysis goes on
with the documented one.

**Robust weights.** Under the chosen reading, the saturated fit is repeated with Huber weights
(iteratively reweighted least squares, `ROBUST_ITERATIONS` passes): a point whose residual norm
exceeds the 95 % radius of a 3-D Gaussian of the residual's robust scale gets weight radius / |r|.
Whatever any combination of library effects can explain keeps full weight, so the weights only tame what no effect
explains (mocap glitches, an EKF reset, a touchdown bump the segmentation missed); every fit and
score of the analysis uses them (`FlightData.weight`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import chi2

from gcs.flightlog import FlightLogError
from gcs.frames import quat_ned_frd_to_enu_flu
from gcs.geometry import quat_conjugate, quat_normalize, quat_to_rotation
from gcs.sim2real.data import THRUST_RATIO_CERTAIN_ERROR, FlightData
from gcs.sim2real.effects import (
    EFFECTS,
    dynamic_columns,
    model_acceleration,
    nominal_base,
    static_columns,
    thrust_direction_acceleration,
)
from gcs.sim2real.fit import bounded_least_squares

DOCUMENTED = "w, x, y, z body(FLU)->world(ENU)"
CONVENTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    DOCUMENTED: lambda q: q,
    "x, y, z, w order": lambda q: np.roll(q, 1, axis=1),
    "world->body (conjugate)": quat_conjugate,
    "body(FRD)->world(NED)": quat_ned_frd_to_enu_flu,
}
"""Readings of the logged quaternion columns compared (name -> quaternion as documented)."""
CLEARLY_BETTER_RSS_RATIO = 0.5
"""Refuse only when another reading leaves at most this share of the documented reading's residual..."""
MIN_EXPLAINED_SHARE = 0.5
"""...and explains at least this share of the measured acceleration's variation."""
NOTEWORTHY_RSS_RATIO = 0.9
"""Another reading that leaves less than this share of the documented reading's residual is worth a warning."""
HUBER_RADIUS = math.sqrt(float(chi2.ppf(0.95, 3)))
"""Huber threshold in robust standard deviations per axis: the 95 % radius of a 3-D Gaussian."""
_CHI2_3_MEDIAN = float(chi2.ppf(0.5, 3))
ROBUST_ITERATIONS = 3
"""Passes of iteratively reweighted least squares (the weights settle within two or three)."""
PROBES: dict[str, dict[str, float]] = {
    "latency": {"latency.delay": 0.05},
    "motor_lag": {"motor_lag.tau": 0.05},
    "ground_effect": {"ground_effect.rotor_radius": 0.1},
}
"""Searched effects enter the saturated model as the signal they add at these sizes, with a free coefficient."""
DOWNWASH_PROBE = {"downwash.width_m": 0.3, "downwash.decay_length_m": 1.0}
_LOW_FLIGHT_M = 0.5


@dataclass(frozen=True)
class SaturatedFit:
    """The saturated model on one flight: residual (M, 3) and the measured variation it was fitted to."""

    residual: np.ndarray
    rss: float
    total: float

    @property
    def explained_share(self) -> float:
        return 1.0 - self.rss / self.total if self.total > 0 else 0.0


def saturated_fit(flight: FlightData, weight: np.ndarray | None = None) -> SaturatedFit:
    """Fit the nominal model plus every library effect at once (searched ones through `PROBES`) to one flight.

    Thrust scale is kept at or above 1 / THRUST_RATIO_CERTAIN_ERROR (no thrust model is off by more),
    so a reading that turns the vehicle upside down cannot be "explained" by a negative thrust, nor
    any motion by switching the thrust off and holding the vehicle up with a constant force.
    """
    w = np.ones(flight.index.shape[0]) if weight is None else weight
    u = thrust_direction_acceleration(flight, {})
    target = flight.measured - flight.filtered(nominal_base(flight, u))
    blocks: list[np.ndarray] = []
    lower: list[float] = []
    for name, effect in EFFECTS.items():
        if (name == "downwash" and flight.neighbours.shape[0] == 0) or not effect.linear:
            continue
        columns = static_columns(flight, name)
        if columns is None:
            columns = dynamic_columns(flight, name, u, DOWNWASH_PROBE if name == "downwash" else {})
        blocks.append(flight.filtered(np.ascontiguousarray(columns)))
        lower.extend([1.0 / THRUST_RATIO_CERTAIN_ERROR - 1.0] if name == "thrust_scale" else effect.lower_bounds)
    nominal = model_acceleration(flight, {})
    low_flight = bool(np.min(flight.height[flight.index]) < _LOW_FLIGHT_M)
    for name, probe in PROBES.items():
        if name == "ground_effect" and not low_flight:
            continue
        blocks.append(flight.filtered(model_acceleration(flight, probe) - nominal)[:, :, None])
        lower.append(-np.inf if name != "ground_effect" else 0.0)
    X = np.concatenate(blocks, axis=2)  # (M, 3, p)
    root = np.sqrt(w)[:, None]
    Xw = (X * root[:, :, None]).reshape(-1, X.shape[2])
    yw = (target * root).reshape(-1)
    beta = bounded_least_squares(Xw.T @ Xw, Xw.T @ yw, np.asarray(lower, dtype=float))
    residual = target - X @ beta
    centred = flight.measured - np.average(flight.measured, axis=0, weights=w)
    return SaturatedFit(residual, float(np.sum(w * np.sum(residual**2, axis=1))),
                        float(np.sum(w * np.sum(centred**2, axis=1))))


def huber_weights(residual: np.ndarray) -> tuple[np.ndarray, float]:
    """Huber weights (M,) of residuals (M, 3) and the robust per-axis scale [m/s^2] they were taken against."""
    norm = np.linalg.norm(residual, axis=1)
    scale = math.sqrt(float(np.median(norm**2)) / _CHI2_3_MEDIAN)
    threshold = HUBER_RADIUS * max(scale, 1e-12)
    return np.minimum(1.0, threshold / np.maximum(norm, 1e-12)), scale


def with_rotation(flight: FlightData, quaternion: np.ndarray) -> FlightData:
    """`flight` with its attitude read from `quaternion` (T, 4) wxyz body->world."""
    return replace(flight, rotation=quat_to_rotation(quat_normalize(quaternion)))


def compare_conventions(flight: FlightData) -> dict[str, SaturatedFit]:
    """The saturated fit under every reading of the logged quaternions (`CONVENTIONS`)."""
    return {name: saturated_fit(with_rotation(flight, read(flight.quaternion))) for name, read in CONVENTIONS.items()}


def check_flight(flight: FlightData) -> FlightData:
    """Decide the attitude convention on the data and set the robust weights (module doc).

    Raises:
        FlightLogError: another reading of columns 'qw,qx,qy,qz' clearly explains the motion better.
    """
    fits = compare_conventions(flight)
    documented = fits[DOCUMENTED]
    name, best = min(((n, f) for n, f in fits.items() if n != DOCUMENTED), key=lambda item: item[1].rss)
    comparison = {n: {"residual_rms_m_s2": _rms(f), "explained_share": f.explained_share} for n, f in fits.items()}
    warnings = list(flight.warnings)
    if best.rss <= CLEARLY_BETTER_RSS_RATIO * documented.rss and best.explained_share >= MIN_EXPLAINED_SHARE:
        raise FlightLogError(
            f"{flight.name}: columns 'qw,qx,qy,qz' read as {name} explain the motion far better than as documented "
            f"({DOCUMENTED}): residual {_rms(best):.3f} against {_rms(documented):.3f} m/s^2 with every effect of "
            f"the library fitted, {100 * best.explained_share:.0f}% of the acceleration explained against "
            f"{100 * documented.explained_share:.0f}%; write the quaternion scalar-first, body(FLU)->world(ENU)"
        )
    if best.rss < NOTEWORTHY_RSS_RATIO * documented.rss:
        warnings.append(
            f"columns 'qw,qx,qy,qz' read as {name} explain the motion slightly better (residual {_rms(best):.3f} "
            f"against {_rms(documented):.3f} m/s^2), not clearly enough to overrule the documented convention"
        )
    weight, scale = huber_weights(documented.residual)  # the unweighted fit is the first IRLS pass
    for _ in range(ROBUST_ITERATIONS - 1):
        weight, scale = huber_weights(saturated_fit(flight, weight).residual)
    checks = {
        "attitude_convention": {"used": DOCUMENTED, "readings": comparison},
        "robust_weights": {"rule": f"Huber: weight {HUBER_RADIUS:.2f} s / |r| where the saturated-model residual "
                           f"norm |r| exceeds {HUBER_RADIUS:.2f} s (s = robust per-axis scale)",
                           "scale_m_s2": scale, "downweighted_share": float(np.mean(weight < 1.0)),
                           "mean_weight": float(np.mean(weight))},
    }
    return replace(flight, weight=weight, warnings=tuple(warnings), checks={**flight.checks, **checks})


def _rms(fit: SaturatedFit) -> float:
    return float(np.sqrt(np.mean(np.sum(fit.residual**2, axis=1))))
