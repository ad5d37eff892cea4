"""Confidence intervals for fitted effect parameters: the fit's covariance, honest about correlated residuals.

For a fit (`FitResult`) on its flights, the Jacobian J of the filtered model acceleration with
respect to every parameter is taken at the estimate (linear coefficients: their regressor
columns; searched parameters: central differences, one-sided at the lower end of the grid). Two
covariances are computed and, per parameter, the larger variance is used:

1. **decimated-count covariance**: RSS / (n_eff - p) (J' W J)^-1, with n_eff the sample count
   decimated to one per filter window (as in the selection's tests): the filtered residual is
   correlated over a window, so counting every evaluation point would shrink the interval;
2. **block (cluster-robust) sandwich**: (J' W J)^-1 (sum_b g_b g_b') (J' W J)^-1 x G / (G - 1) with
   g_b = sum over the points of block b of w J' r, blocks of `BLOCK_S` seconds of each flight (one
   manoeuvre or so): a misfit that is structured over a manoeuvre (real data) widens the interval as
   the manoeuvres disagree, which an i.i.d. covariance would hide. It is the analytic version of a
   block bootstrap over manoeuvres.

The interval is estimate +/- t x sd (Student t, G - 1 or n_eff - p degrees of freedom, the
smaller), clipped at the parameter's physical lower bound (drag, rates >= 0; searched delays,
lags and radii >= their grid's first value).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import t as student_t

from gcs.sim2real.data import FlightData
from gcs.sim2real.effects import (
    EFFECTS,
    dynamic_columns,
    model_acceleration,
    static_columns,
    thrust_direction_acceleration,
)
from gcs.sim2real.fit import FitResult, fit_effects, residuals
from gcs.sim2real.selection import effective_samples

CONFIDENCE = 0.95
"""Two-sided level of the reported intervals."""
BLOCK_S = 2.0
"""Length of the blocks (about one manoeuvre) of the cluster-robust covariance [s]."""
_RELATIVE_STEP = 0.5
"""Finite-difference step of a searched parameter, as a fraction of its grid spacing at the estimate."""
METHOD = (
    f"{100 * CONFIDENCE:.0f}% intervals: the larger of the window-decimated covariance and a {BLOCK_S:g} s "
    "block (cluster-robust) sandwich covariance, Student t"
)


@dataclass(frozen=True)
class Linearisation:
    """The fitted model linearised at the estimate, stacked over flights.

    Attributes:
        keys: parameter keys 'effect.param' in column order.
        jacobian: d(filtered model)/d(parameter), weighted by sqrt(w), (N, p) with N = 3 x points.
        residual: weighted residual (N,).
        blocks: block label of each row (N,).
    """

    keys: tuple[str, ...]
    jacobian: np.ndarray
    residual: np.ndarray
    blocks: np.ndarray


def parameter_keys(fit: FitResult) -> list[str]:
    """'effect.param' of every parameter of a fit: linear coefficients first, then searched, per effect."""
    return [f"{name}.{p}" for name in fit.effects for p in (*EFFECTS[name].linear, *EFFECTS[name].searched)]


def linearise(flights: Sequence[FlightData], fit: FitResult) -> Linearisation:
    """Jacobian and residual of `fit` on `flights` (see `Linearisation`)."""
    keys = parameter_keys(fit)
    rows, res, labels = [], [], []
    offset = 0
    for flight, r in zip(flights, residuals(flights, fit.params), strict=True):
        columns = [_column(flight, fit, key) for key in keys]
        J = np.stack(columns, axis=2) if columns else np.zeros((*r.shape, 0))  # (M, 3, p)
        root = np.sqrt(flight.weight)
        rows.append((J * root[:, None, None]).reshape(-1, len(keys)))
        res.append((r * root[:, None]).reshape(-1))
        block = np.floor(flight.t[flight.index] / BLOCK_S).astype(int) + offset
        labels.append(np.repeat(block, 3))
        offset = int(block.max()) + 1
    return Linearisation(tuple(keys), np.concatenate(rows), np.concatenate(res), np.concatenate(labels))


def _column(flight: FlightData, fit: FitResult, key: str) -> np.ndarray:
    """d(filtered model acceleration)/d(parameter `key`) at the estimate, (M, 3)."""
    name, parameter = key.split(".", 1)
    effect = EFFECTS[name]
    params = fit.params
    if parameter in effect.linear:
        columns = static_columns(flight, name)
        if columns is None:
            columns = dynamic_columns(flight, name, thrust_direction_acceleration(flight, params), params)
        return flight.filtered(np.ascontiguousarray(columns[:, :, effect.linear.index(parameter)]))
    grid = effect.searched[parameter]
    value = params[key]
    spacing = float(np.interp(value, grid[1:], np.diff(grid))) if grid.shape[0] > 1 else max(abs(value), 1e-3)
    step = _RELATIVE_STEP * spacing
    low = max(value - step, float(grid[0]))
    high = value + step
    plus = model_acceleration(flight, {**params, key: high})
    minus = model_acceleration(flight, {**params, key: low})
    return flight.filtered(plus - minus) / (high - low)


def lower_bound(key: str) -> float:
    """Physical lower bound of a parameter in reported units (k's bound is on k - 1)."""
    name, parameter = key.split(".", 1)
    effect = EFFECTS[name]
    if parameter in effect.linear:
        bound = effect.lower_bounds[effect.linear.index(parameter)]
        return bound + 1.0 if (name, parameter) == ("thrust_scale", "k") else bound
    return float(effect.searched[parameter][0])


def parameter_intervals(flights: Sequence[FlightData], fit: FitResult) -> dict[str, tuple[float, float]]:
    """`CONFIDENCE` interval of every parameter of `fit` ('effect.param' -> (low, high)), see the module doc."""
    if not fit.effects:
        return {}
    lin = linearise(flights, fit)
    p = len(lin.keys)
    bread = np.linalg.pinv(lin.jacobian.T @ lin.jacobian)
    n_eff = effective_samples(flights)
    rss = float(lin.residual @ lin.residual)
    dof = max(n_eff - p, 1.0)
    decimated = rss / dof * np.diag(bread)
    labels, inverse = np.unique(lin.blocks, return_inverse=True)
    scores = np.zeros((labels.shape[0], p))
    np.add.at(scores, inverse, lin.jacobian * lin.residual[:, None])
    groups = labels.shape[0]
    sandwich = np.diag(bread @ (scores.T @ scores) @ bread) * groups / max(groups - 1, 1)
    sd = np.sqrt(np.maximum(decimated, sandwich))
    quantile = float(student_t.ppf(0.5 + CONFIDENCE / 2.0, max(min(groups - 1, dof), 1)))
    out = {}
    for key, spread in zip(lin.keys, sd, strict=True):
        value = fit.params[key]
        low = max(value - quantile * spread, lower_bound(key))
        out[key] = (float(low), float(value + quantile * spread))
    return out


def effect_intervals(intervals: dict[str, tuple[float, float]], effect: str) -> dict[str, list[float]]:
    """The intervals of one effect's parameters, keyed by parameter name (the JSON form)."""
    prefix = f"{effect}."
    return {key[len(prefix):]: [low, high] for key, (low, high) in intervals.items() if key.startswith(prefix)}


def holdout_consistency(
    fit_flights: Sequence[FlightData], holdout_flights: Sequence[FlightData], final: FitResult,
    fit_intervals: dict[str, tuple[float, float]],
) -> dict[str, object] | None:
    """The selected effects refitted on the held-out flights alone, against the fit flights' intervals.

    Flights of one vehicle can need different parameters (another battery, payload or mass setting):
    then no single set of parameters explains both, and the result must say so. None when nothing
    was selected.
    """
    if not final.effects:
        return None
    refit = fit_effects(holdout_flights, final.effects, around=final.params)
    intervals = parameter_intervals(holdout_flights, refit)
    differing = [key for key, (low, high) in intervals.items()
                 if key in fit_intervals and (high < fit_intervals[key][0] or low > fit_intervals[key][1])]
    statement = "the held-out flights alone give parameters within the fit flights' intervals"
    if differing:
        parts = ", ".join(f"{key} {refit.params[key]:.3g} [{intervals[key][0]:.3g}, {intervals[key][1]:.3g}] against "
                          f"{final.params[key]:.3g} [{fit_intervals[key][0]:.3g}, {fit_intervals[key][1]:.3g}]"
                          for key in differing)
        statement = (f"the held-out flights need other parameters ({parts}): the flights differ (battery, payload, "
                     "mass setting?), so no one set of parameters explains both")
    return {
        "params": {key: refit.params[key] for key in intervals},
        "intervals": {key: list(value) for key, value in intervals.items()},
        "consistent": not differing,
        "differing": differing,
        "statement": statement,
    }
