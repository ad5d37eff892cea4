"""Fitting a set of effects to the residual of many flights jointly.

Linear coefficients come from one pooled least-squares problem (normal equations summed over
flights, bounds by `scipy.optimize.lsq_linear` on the small Cholesky-reduced system); searched
parameters by a grid search with bounded scalar refinement, coordinate-wise when an effect set
has several. Every comparison uses the matched-filtered signals at the decimated evaluation
points of each flight (see `gcs.sim2real.signals`), so a fit costs a few strided dot products.
Each evaluation point counts with its robust weight (`FlightData.weight`, Huber weights from
`gcs.sim2real.checks`): the sums of squares here are weighted sums.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear, minimize_scalar

from gcs.sim2real.data import FlightData
from gcs.sim2real.effects import (
    EFFECTS,
    dynamic_columns,
    model_acceleration,
    nominal_base,
    reported_value,
    static_columns,
    thrust_direction_acceleration,
)

_REFINE_ITERATIONS = 14
_COORDINATE_SWEEPS = 2
_LOCAL_GRID_STEPS = 2


@dataclass(frozen=True)
class FitResult:
    """Fitted effects.

    Attributes:
        effects: effect names, in the order added.
        params: 'effect.parameter' -> value in the reported units (JSON / vehicle config).
        rss: weighted residual sum of squares over all flights' evaluation points [(m/s^2)^2].
        points: number of evaluation points (each has 3 axes).
    """

    effects: tuple[str, ...]
    params: dict[str, float]
    rss: float
    points: int

    def effect_params(self, name: str) -> dict[str, float]:
        prefix = f"{name}."
        return {key[len(prefix) :]: value for key, value in self.params.items() if key.startswith(prefix)}

    @property
    def parameter_count(self) -> int:
        return sum(EFFECTS[name].parameter_count for name in self.effects)


class _Problem:
    """Caches the filtered columns that depend on no searched parameter, per flight."""

    def __init__(self, flights: Sequence[FlightData], effects: Sequence[str]) -> None:
        self.flights = list(flights)
        self.effects = tuple(effects)
        self.linear = [(name, coefficient) for name in self.effects for coefficient in EFFECTS[name].linear]
        self.bounds = np.array([b for name in self.effects for b in EFFECTS[name].lower_bounds])
        self.static: list[dict[str, np.ndarray]] = []
        for flight in self.flights:
            cache = {}
            for name in self.effects:
                columns = static_columns(flight, name)
                if columns is not None:
                    cache[name] = flight.filtered(np.ascontiguousarray(columns))
            self.static.append(cache)

    def solve(self, searched: dict[str, float]) -> tuple[dict[str, float], float]:
        """Best linear coefficients for fixed searched parameters; returns (all params, rss)."""
        p = len(self.linear)
        gram = np.zeros((p, p))
        moment = np.zeros(p)
        total = 0.0
        for flight, cache in zip(self.flights, self.static, strict=True):
            u = thrust_direction_acceleration(flight, searched)
            root_weight = np.sqrt(flight.weight)[:, None]
            target = (flight.measured - flight.filtered(nominal_base(flight, u))) * root_weight
            total += float(np.sum(target**2))
            if p == 0:
                continue
            blocks = []
            for name in self.effects:
                if not EFFECTS[name].linear:
                    continue
                if name in cache:
                    blocks.append(cache[name])
                else:
                    blocks.append(flight.filtered(dynamic_columns(flight, name, u, searched)))
            X = (np.concatenate(blocks, axis=2) * root_weight[:, :, None]).reshape(-1, p)
            gram += X.T @ X
            moment += X.T @ target.reshape(-1)
        params = dict(searched)
        if p == 0:
            return params, total
        beta = bounded_least_squares(gram, moment, self.bounds)
        rss = max(total - 2.0 * float(beta @ moment) + float(beta @ gram @ beta), 0.0)
        for (name, coefficient), value in zip(self.linear, beta, strict=True):
            params[f"{name}.{coefficient}"] = reported_value(name, coefficient, float(value))
        return params, rss


def bounded_least_squares(gram: np.ndarray, moment: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """argmin b' G b - 2 m' b subject to b >= lower, for a small positive semi-definite G."""
    scale = np.sqrt(np.maximum(np.diag(gram), 1e-30))
    g = gram / np.outer(scale, scale) + 1e-12 * np.eye(gram.shape[0])
    m = moment / scale
    unconstrained = np.linalg.solve(g, m)
    if np.all(unconstrained * scale >= lower):
        return unconstrained / scale
    chol = np.linalg.cholesky(g)
    rhs = np.linalg.solve(chol, m)  # ||L' b - rhs||^2 = b' g b - 2 m' b + const
    result = lsq_linear(chol.T, rhs, bounds=(lower * scale, np.full_like(lower, np.inf)))
    return np.asarray(result.x) / scale


def fit_effects(
    flights: Sequence[FlightData], effects: Sequence[str], *, around: dict[str, float] | None = None
) -> FitResult:
    """Fit the effects jointly on the flights (the nominal model when `effects` is empty).

    Args:
        around: searched parameters of an earlier fit of the same effects; the grid search is then
            limited to `_LOCAL_GRID_STEPS` grid points either side of them (a refit on other flights).
    """
    problem = _Problem(flights, effects)
    points = sum(int(f.index.shape[0]) for f in flights)
    keys = [(name, parameter) for name in problem.effects for parameter in EFFECTS[name].searched]
    searched = {f"{name}.{parameter}": float(EFFECTS[name].searched[parameter][0]) for name, parameter in keys}
    if around:
        searched.update({key: value for key, value in around.items() if key in searched})
    if not keys:
        params, rss = problem.solve({})
        return FitResult(problem.effects, params, rss, points)
    best_rss = np.inf
    best_params: dict[str, float] = {}
    for _ in range(_COORDINATE_SWEEPS if len(keys) > 1 else 1):
        for name, parameter in keys:
            key = f"{name}.{parameter}"
            grid = EFFECTS[name].searched[parameter]
            if around and key in around:
                centre = int(np.argmin(np.abs(grid - around[key])))
                grid = grid[max(centre - _LOCAL_GRID_STEPS, 0) : centre + _LOCAL_GRID_STEPS + 1]

            def objective(value: float, key: str = key) -> float:
                return problem.solve({**searched, key: float(value)})[1]

            scores = np.array([objective(v) for v in grid])
            i = int(np.argmin(scores))
            low, high = grid[max(i - 1, 0)], grid[min(i + 1, grid.shape[0] - 1)]
            value = float(grid[i])
            if high > low:
                refined = minimize_scalar(
                    objective, bounds=(low, high), method="bounded", options={"maxiter": _REFINE_ITERATIONS}
                )
                if refined.fun < scores[i]:
                    value = float(refined.x)
            searched[key] = value
        best_params, best_rss = problem.solve(searched)
    return FitResult(problem.effects, best_params, best_rss, points)


def residuals(flights: Sequence[FlightData], params: dict[str, float]) -> list[np.ndarray]:
    """Measured minus model filtered acceleration at each flight's evaluation points, [(M, 3)]."""
    return [flight.measured - flight.filtered(model_acceleration(flight, params)) for flight in flights]


def weighted_mse(flights: Sequence[FlightData], res: Sequence[np.ndarray]) -> float:
    """Robust-weighted mean squared residual norm [(m/s^2)^2] of residuals (M, 3) per flight."""
    total = sum(float(np.sum(f.weight * np.sum(r**2, axis=1))) for f, r in zip(flights, res, strict=True))
    return total / max(sum(float(np.sum(f.weight)) for f in flights), 1e-12)

