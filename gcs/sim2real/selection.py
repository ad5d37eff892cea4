"""Forward selection of effects with held-out scoring and autocorrelation-aware significance tests.

At each step every remaining effect is added to the current set, the set is refitted on the
fit flights, and the candidate is scored on the held-out flights (parameters frozen). A
candidate is *significant* when both tests pass at level alpha / K (Bonferroni over the K
candidates of the step):

1. an F-test on the fit flights, nested models, with the candidate's parameter count
   (linear coefficients plus searched parameters, so a grid search pays for itself) and the
   sample count decimated to one per filter window: the filtered residual is correlated over
   a window, so counting every sample would make any wiggle "significant";
2. a likelihood-ratio test on the held-out flights with the parameters frozen: with the same
   decimated sample count n, n ln(RSS_base / RSS_candidate) against chi-square with the
   candidate's parameter count. Out of sample a spurious effect *raises* the RSS, so this is
   conservative under the null.

A Diebold-Mariano test (held-out loss differences with a Newey-West variance,
`HOLDOUT_BANDWIDTH_S`) is reported too but does not gate: its power is limited by the number
of independent manoeuvres (a 20 s step flight has six), not by the number of samples.

and its held-out improvement (the relative drop of the held-out mean squared residual) is at
least `MIN_HOLDOUT_IMPROVEMENT`. The significant candidate with the largest held-out
improvement joins the set; selection stops when none is significant.

**Alternatives.** Other significant candidates of a step that explain the held-out flights about
as well as the one chosen are its alternatives: the held-out flights cannot tell them apart (the
Diebold-Mariano test that the chosen one's held-out loss is lower gives p >= `ALTERNATIVE_LEVEL`),
or the difference does not matter (their held-out improvements differ by less than
`MIN_HOLDOUT_IMPROVEMENT`, the size below which the selection calls no improvement relevant).
Flights that cannot separate two effects must say so, not pick one with false confidence.

All means of squared residuals are weighted by the robust weights (`FlightData.weight`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2, norm
from scipy.stats import f as f_distribution

from gcs.sim2real.data import FlightData
from gcs.sim2real.effects import EFFECTS
from gcs.sim2real.fit import FitResult, fit_effects, residuals, weighted_mse
from gcs.sim2real.signals import long_run_variance

DEFAULT_ALPHA = 0.01
"""Family-wise false-selection level per step (before the Bonferroni split)."""
HOLDOUT_BANDWIDTH_S = 1.0
"""Newey-West bandwidth [s] for the held-out loss differences (structured residuals correlate for ~1 s)."""
MIN_HOLDOUT_IMPROVEMENT = 0.05
"""A candidate must cut the held-out mean squared residual by at least this fraction."""
GROUND_EFFECT_MAX_HEIGHT_M = 0.5
"""Ground effect is only a candidate when some flight flies below this height [m]."""
ALTERNATIVE_LEVEL = 0.05
"""A significant candidate is an alternative unless the chosen one is better on the held-out flights at this level."""


@dataclass(frozen=True)
class CandidateScore:
    """One candidate effect tried on top of a base set.

    Attributes:
        effect: effect name.
        fit: the joint fit of base + effect.
        holdout_improvement: 1 - MSE_holdout(base + effect) / MSE_holdout(base).
        fit_improvement: the same on the fit flights.
        f_pvalue: F-test p-value on the fit flights (decimated).
        holdout_pvalue: held-out likelihood-ratio p-value (decimated).
        dm_pvalue: Diebold-Mariano p-value on the held-out flights (reported only).
        significant: both tests pass at alpha / K and the improvement is large enough.
        holdout_residuals: the held-out residuals (M, 3) per flight with this candidate.
    """

    effect: str
    fit: FitResult
    holdout_improvement: float
    fit_improvement: float
    f_pvalue: float
    holdout_pvalue: float
    dm_pvalue: float
    significant: bool
    holdout_residuals: list[np.ndarray] = field(default_factory=list, repr=False, compare=False)


@dataclass(frozen=True)
class Alternative:
    """A candidate that explains the held-out flights about as well as the effect chosen at its step.

    Attributes:
        score: the candidate on the same base as the chosen effect.
        instead_of: the chosen effect.
        pvalue: Diebold-Mariano p-value that the chosen effect's held-out loss is lower.
        chosen_fit_improvement: the chosen effect's improvement on the fit flights (the fit flights may
            favour the alternative).
    """

    score: CandidateScore
    instead_of: str
    pvalue: float
    chosen_fit_improvement: float = 0.0


@dataclass(frozen=True)
class Selection:
    """Outcome of `forward_select`.

    Attributes:
        nominal: the nominal model (no effect) fitted (nothing to fit) on the fit flights.
        final: the selected set's joint fit (equals `nominal` when nothing is significant).
        alone: each applicable effect alone on top of the nominal model.
        steps: the candidates scored at each forward step.
        alternatives: per selected effect (in order), the candidates of its step the held-out
            flights cannot tell from it.
    """

    nominal: FitResult
    final: FitResult
    alone: list[CandidateScore]
    steps: list[list[CandidateScore]] = field(default_factory=list)
    alternatives: list[list[Alternative]] = field(default_factory=list)

    @property
    def selected(self) -> tuple[str, ...]:
        return self.final.effects


def applicable_effects(flights: Sequence[FlightData], excluded: Sequence[str] = ()) -> list[str]:
    """Effects the data can reveal: downwash needs other agents, ground effect low flight; minus `excluded`
    (effects the signals cannot observe, e.g. a thrust scale under a hover calibration)."""
    return [name for name in EFFECTS if name not in excluded and not_applicable_reason(name, flights) is None]


def not_applicable_reason(name: str, flights: Sequence[FlightData]) -> str | None:
    """Why an effect cannot show in these flights at all, or None."""
    if name == "downwash" and not any(f.neighbours.shape[0] for f in flights):
        return "no other agent flew in these flights"
    if name == "ground_effect" and all(f.meta.get("height_above_ground", True) is False for f in flights):
        return "the logs' height is not above the ground (z = 0 is the EKF origin, sidecar height_above_ground)"
    above_ground = [f for f in flights if f.meta.get("height_above_ground", True) is not False]
    low = [f for f in above_ground if np.min(f.height[f.index]) < GROUND_EFFECT_MAX_HEIGHT_M]
    if name == "ground_effect" and not low:
        return f"no flight went below {GROUND_EFFECT_MAX_HEIGHT_M:g} m"
    return None


def f_test_pvalue(rss_base: float, rss_new: float, extra: int, total: int, effective_samples: float) -> float:
    """P-value of the nested-model F-test with `effective_samples` independent scalar samples."""
    dof = effective_samples - total
    if extra <= 0 or dof <= 1 or rss_new <= 0:
        return 1.0 if rss_new >= rss_base else 0.0
    statistic = ((rss_base - rss_new) / extra) / (rss_new / dof)
    return float(f_distribution.sf(statistic, extra, dof)) if statistic > 0 else 1.0


def holdout_lr_pvalue(mse_base: float, mse_new: float, extra: int, effective_samples: float) -> float:
    """P-value of the Gaussian likelihood ratio n ln(MSE_base / MSE_new) ~ chi2(extra), 1 when no gain."""
    if mse_new <= 0 or mse_new >= mse_base:
        return 1.0
    return float(chi2.sf(effective_samples * np.log(mse_base / mse_new), max(extra, 1)))


def diebold_mariano_pvalue(
    base: Sequence[np.ndarray], new: Sequence[np.ndarray], bandwidths: Sequence[int],
    weights: Sequence[np.ndarray] | None = None,
) -> float:
    """One-sided p-value that `new` residuals (list of (M, 3)) have a lower expected (weighted) squared norm."""
    total = 0.0
    variance = 0.0
    if weights is None:
        weights = [np.ones(r.shape[0]) for r in base]
    for r0, r1, bandwidth, w in zip(base, new, bandwidths, weights, strict=True):
        d = w * (np.sum(r0**2, axis=1) - np.sum(r1**2, axis=1))
        total += float(np.sum(d))
        if d.shape[0] > 2:
            variance += d.shape[0] * max(long_run_variance(d, bandwidth), 0.0)
    if variance <= 0:
        return 0.0 if total > 0 else 1.0
    return float(norm.sf(total / np.sqrt(variance)))


def effective_samples(flights: Sequence[FlightData]) -> float:
    """Scalar samples after decimating to one per filter window (3 axes per point)."""
    total = 0.0
    for f in flights:
        spacing = float(np.median(np.diff(f.index))) if f.index.shape[0] > 1 else 1.0
        total += 3.0 * f.index.shape[0] * min(spacing / f.filter.window, 1.0)
    return total


def _bandwidths(flights: Sequence[FlightData]) -> list[int]:
    out = []
    for f in flights:
        spacing = float(np.median(np.diff(f.index))) * f.dt if f.index.shape[0] > 1 else f.dt
        out.append(round(HOLDOUT_BANDWIDTH_S / spacing))
    return out


def score_candidate(
    name: str,
    base: FitResult,
    fit_flights: Sequence[FlightData],
    holdout_flights: Sequence[FlightData],
    base_holdout: Sequence[np.ndarray],
    level: float,
) -> CandidateScore:
    """Fit base + `name` and test it against `base` (see the module doc)."""
    fit = fit_effects(fit_flights, (*base.effects, name))
    new_holdout = residuals(holdout_flights, fit.params)
    mse_base, mse_new = weighted_mse(holdout_flights, base_holdout), weighted_mse(holdout_flights, new_holdout)
    holdout_improvement = 1.0 - mse_new / mse_base if mse_base > 0 else 0.0
    fit_improvement = 1.0 - fit.rss / base.rss if base.rss > 0 else 0.0
    f_p = f_test_pvalue(
        base.rss, fit.rss, EFFECTS[name].parameter_count, fit.parameter_count, effective_samples(fit_flights)
    )
    dm_p = diebold_mariano_pvalue(base_holdout, new_holdout, _bandwidths(holdout_flights),
                                  [f.weight for f in holdout_flights])
    holdout_p = holdout_lr_pvalue(mse_base, mse_new, EFFECTS[name].parameter_count, effective_samples(holdout_flights))
    significant = f_p < level and holdout_p < level and holdout_improvement >= MIN_HOLDOUT_IMPROVEMENT
    return CandidateScore(name, fit, holdout_improvement, fit_improvement, f_p, holdout_p, dm_p, significant,
                          new_holdout)


def forward_select(
    fit_flights: Sequence[FlightData],
    holdout_flights: Sequence[FlightData],
    *,
    candidates: Sequence[str] | None = None,
    alpha: float = DEFAULT_ALPHA,
    max_effects: int = 4,
    unobservable: Sequence[str] = (),
) -> Selection:
    """Select effects by forward selection (see the module doc); `unobservable` effects are no candidates."""
    names = (
        [n for n in candidates if n not in unobservable] if candidates is not None
        else applicable_effects([*fit_flights, *holdout_flights], unobservable)
    )
    nominal = fit_effects(fit_flights, ())
    nominal_holdout = residuals(holdout_flights, nominal.params)
    level = alpha / max(len(names), 1)
    alone = [score_candidate(n, nominal, fit_flights, holdout_flights, nominal_holdout, level) for n in names]
    current, current_holdout = nominal, nominal_holdout
    steps: list[list[CandidateScore]] = []
    alternatives: list[list[Alternative]] = []
    step_scores = alone
    while len(current.effects) < max_effects:
        passing = [s for s in step_scores if s.significant]
        if not passing:
            break
        best = max(passing, key=lambda s: s.holdout_improvement)
        steps.append(step_scores)
        alternatives.append(_alternatives(best, passing, holdout_flights))
        current = best.fit
        current_holdout = residuals(holdout_flights, current.params)
        remaining = [n for n in names if n not in current.effects]
        if not remaining:
            break
        level = alpha / len(remaining)
        step_scores = [
            score_candidate(n, current, fit_flights, holdout_flights, current_holdout, level) for n in remaining
        ]
    return Selection(nominal=nominal, final=current, alone=alone, steps=steps, alternatives=alternatives)


def _alternatives(
    best: CandidateScore, passing: Sequence[CandidateScore], holdout_flights: Sequence[FlightData]
) -> list[Alternative]:
    """The significant candidates the held-out flights cannot tell from `best` (module doc)."""
    out = []
    for other in passing:
        if other is best:
            continue
        p = diebold_mariano_pvalue(other.holdout_residuals, best.holdout_residuals, _bandwidths(holdout_flights),
                                   [f.weight for f in holdout_flights])
        equivalent = abs(best.holdout_improvement - other.holdout_improvement) < MIN_HOLDOUT_IMPROVEMENT
        if p >= ALTERNATIVE_LEVEL or equivalent:
            out.append(Alternative(other, best.effect, p, best.fit_improvement))
    return sorted(out, key=lambda a: -a.score.holdout_improvement)
