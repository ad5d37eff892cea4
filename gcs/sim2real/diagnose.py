"""`diagnose`: flight logs in, the gap diagnosis out (pure: FlightLog objects in, plain data out).

Flights are groups of agent logs flown together (one group per flight; other agents of the
group are the neighbours that downwash needs). Every agent log is analysed. Besides the
selected effects the result carries each parameter's confidence interval
(`gcs.sim2real.uncertainty`), the alternatives the held-out flights cannot tell from the selected
effects, whether each effect could show in these flights at all (`gcs.sim2real.observability`)
and, per file, what was left out and why. The result serialises to the JSON documented in
docs/sim2real.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs.flightlog import FlightLog, UnanalysableFlightError
from gcs.sim2real.checks import check_flight
from gcs.sim2real.data import DEFAULT_WINDOW_S, FlightData, NominalModel, prepare_flight
from gcs.sim2real.effects import EFFECTS
from gcs.sim2real.fit import FitResult, residuals, weighted_mse
from gcs.sim2real.localize import localize
from gcs.sim2real.observability import observability, separating_manoeuvre
from gcs.sim2real.predict import HORIZONS_S, prediction_rms
from gcs.sim2real.selection import (
    DEFAULT_ALPHA,
    MIN_HOLDOUT_IMPROVEMENT,
    Alternative,
    CandidateScore,
    Selection,
    forward_select,
    not_applicable_reason,
)
from gcs.sim2real.uncertainty import METHOD, effect_intervals, holdout_consistency, parameter_intervals
from gcs.vehicle import EffectsConfig, VehicleConfig


@dataclass(frozen=True)
class Unanalysed:
    """A log the analysis could not use, and why (`UnanalysableFlightError`)."""

    source: str
    reason: str
    role: str  # "fit" or "holdout"

    def to_json(self) -> dict[str, str]:
        return {"source": self.source, "role": self.role, "reason": self.reason}


class NoAnalysableFlightError(UnanalysableFlightError):
    """Every fit log, or every held-out log, is unanalysable: there is nothing to diagnose."""

    def __init__(self, unanalysed: Sequence[Unanalysed]) -> None:
        self.unanalysed = tuple(unanalysed)
        roles = sorted({u.role for u in unanalysed})
        super().__init__(
            f"no analysable {' or '.join(roles)} flight: " + "; ".join(u.reason for u in self.unanalysed)
        )

    def to_json(self) -> dict[str, Any]:
        """The diagnosis JSON of docs/sim2real.md §6 for "nothing to analyse": empty results, and why."""
        return {
            "selected": [],
            "candidates": [],
            "gap": None,
            "prediction": {},
            "localization": [],
            "steps": [],
            "alternatives": [],
            "observability": [],
            "files": [],
            "unanalysed": [u.to_json() for u in self.unanalysed],
            "conclusion": str(self),
        }


NOISE_FLOOR_MARGIN = 3.0
"""A held-out residual this many times the noise floor is called far above it (there is unexplained structure)."""


@dataclass(frozen=True)
class Diagnosis:
    """Everything the tool found; `to_json` gives the documented JSON.

    Attributes:
        intervals: confidence interval of each selected parameter ('effect.param' -> (low, high)).
        candidate_intervals: per alone candidate, its parameters' intervals.
        observability: per effect, whether these flights could show it (`observability.observability`).
        unobservable: effects the signals cannot carry at all, with the reason (calibration, no low flight ...).
        consistency: the selected effects refitted on the held-out flights (`uncertainty.holdout_consistency`).
    """

    selection: Selection
    fit_flights: list[FlightData]
    holdout_flights: list[FlightData]
    fit_before: list[np.ndarray]
    fit_after: list[np.ndarray]
    holdout_before: list[np.ndarray]
    holdout_after: list[np.ndarray]
    localization: list[dict[str, Any]]
    prediction: dict[str, dict[str, float]]
    noise_floor_m_s2: float
    unanalysed: tuple[Unanalysed, ...] = ()
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)
    candidate_intervals: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    observability: list[dict[str, Any]] = field(default_factory=list)
    unobservable: dict[str, str] = field(default_factory=dict)
    consistency: dict[str, Any] | None = None

    @property
    def selected(self) -> tuple[str, ...]:
        return self.selection.selected

    @property
    def params(self) -> dict[str, float]:
        return self.selection.final.params

    def effects_config(self) -> EffectsConfig:
        """The selected effects as a vehicle-config `effects` block."""
        return EffectsConfig.model_validate(effect_dict(self.selection.final))

    def alternatives_json(self) -> list[dict[str, Any]]:
        """Per selected effect, the candidates of its step that explain the held-out flights about as well."""
        out = []
        for alternatives in self.selection.alternatives:
            for alt in alternatives:
                name = alt.score.effect
                out.append({
                    "effect": name,
                    "instead_of": alt.instead_of,
                    "params": alt.score.fit.effect_params(name),
                    "intervals": effect_intervals(self.candidate_intervals.get(f"step:{alt.instead_of}:{name}", {}),
                                                  name),
                    "holdout_improvement": alt.score.holdout_improvement,
                    "fit_improvement": alt.score.fit_improvement,
                    "holdout_dm_p": alt.pvalue,
                    "separating_manoeuvre": separating_manoeuvre(alt.instead_of, name),
                })
        return out

    def to_json(self) -> dict[str, Any]:
        sel = self.selection
        return {
            "selected": [{"effect": n, "params": sel.final.effect_params(n),
                          "intervals": effect_intervals(self.intervals, n)} for n in sel.selected],
            "candidates": [_candidate_json(c, self.candidate_intervals.get(c.effect, {}))
                           for c in sorted(sel.alone, key=lambda c: -c.holdout_improvement)],
            "alternatives": self.alternatives_json(),
            "interval_method": METHOD,
            "holdout_consistency": self.consistency,
            "observability": self.observability,
            "gap": {
                "fit": {"before": _rms(self.fit_flights, self.fit_before), "after": _rms(self.fit_flights,
                                                                                          self.fit_after)},
                "holdout": {"before": _rms(self.holdout_flights, self.holdout_before),
                            "after": _rms(self.holdout_flights, self.holdout_after)},
                "noise_floor": self.noise_floor_m_s2,
                "units": "RMS of the filtered acceleration residual, robust-weighted [m/s^2]",
            },
            "prediction": self.prediction,
            "localization": self.localization,
            "steps": [
                [{"effect": c.effect, "holdout_improvement": c.holdout_improvement, "significant": c.significant}
                 for c in step]
                for step in sel.steps
            ],
            "files": [file_record(f, "fit") for f in self.fit_flights]
            + [file_record(f, "holdout") for f in self.holdout_flights],
            "unanalysed": [u.to_json() for u in self.unanalysed],
            "conclusion": self.conclusion(),
        }

    def conclusion(self) -> str:
        skipped = f" ({len(self.unanalysed)} log(s) not analysable, see unanalysed)" if self.unanalysed else ""
        before, after = _rms(self.holdout_flights, self.holdout_before), _rms(self.holdout_flights, self.holdout_after)
        unobservable = [e["effect"] for e in self.observability if e["status"] == "unobservable"]
        tail = f"; unobservable in these flights: {', '.join(unobservable)} (see observability)" if unobservable else ""
        tail += "".join(_hint(c, self.candidate_intervals.get(c.effect, {})) for c in self.selection.alone
                        if c.effect not in self.selected and c.effect in unobservable)
        if not self.selected:
            text = "no significant unmodelled effect"
            if after > NOISE_FLOOR_MARGIN * self.noise_floor_m_s2:
                text += (f", but the held-out residual ({after:.3f} m/s^2) stays {after / self.noise_floor_m_s2:.0f} x "
                         "the noise floor: the fit flights do not explain the held-out flights")
            return text + tail + skipped
        found = ", ".join(f"{n} ({_interval_text(self.params, self.intervals, n)})" for n in self.selected)
        ambiguous = "".join(_ambiguity(a) for alternatives in self.selection.alternatives for a in alternatives)
        differ = f"; {self.consistency['statement']}" if self.consistency and not self.consistency["consistent"] else ""
        return (f"selected {found}: held-out residual RMS {before:.3f} -> {after:.3f} m/s^2{ambiguous}{differ}{tail}"
                f"{skipped}")

    def with_vehicle(self, vehicle: VehicleConfig) -> VehicleConfig:
        """`vehicle` with the fitted effects (replacing its `effects` block)."""
        return vehicle.with_effects(self.effects_config())


def _hint(candidate: CandidateScore, intervals: dict[str, tuple[float, float]]) -> str:
    """A candidate the tests could not confirm that would still cut the held-out residual noticeably."""
    if candidate.holdout_improvement < MIN_HOLDOUT_IMPROVEMENT:
        return ""
    described = _interval_text(candidate.fit.params, intervals, candidate.effect)
    return (f"; {candidate.effect} ({described}) would cut the held-out residual by "
            f"{100 * candidate.holdout_improvement:.0f}% but is not significant on these flights (F-test p "
            f"{candidate.f_pvalue:.2g}, held-out p {candidate.holdout_pvalue:.2g}): fly what reveals it to confirm it")


def _ambiguity(alt: Alternative) -> str:
    """The conclusion's sentence for an alternative."""
    favoured = round(alt.score.fit_improvement, 3) > round(alt.chosen_fit_improvement, 3)
    fit_note = (f", and the fit flights favour {alt.score.effect}: fit improvement {alt.score.fit_improvement:.3f} "
                f"against {alt.chosen_fit_improvement:.3f}") if favoured else ""
    return (f"; these flights cannot separate {alt.instead_of} from {alt.score.effect} (held-out improvement "
            f"{alt.score.holdout_improvement:.3f}{fit_note}; to separate: "
            f"{separating_manoeuvre(alt.instead_of, alt.score.effect)})")


def _candidate_json(c: CandidateScore, intervals: dict[str, tuple[float, float]]) -> dict[str, Any]:
    return {
        "effect": c.effect,
        "params": c.fit.effect_params(c.effect),
        "intervals": effect_intervals(intervals, c.effect),
        "holdout_improvement": c.holdout_improvement,
        "fit_improvement": c.fit_improvement,
        "f_test_p": c.f_pvalue,
        "holdout_test_p": c.holdout_pvalue,
        "holdout_dm_p": c.dm_pvalue,
        "significant": c.significant,
    }


def _interval_text(params: dict[str, float], intervals: dict[str, tuple[float, float]], effect: str) -> str:
    """'k 1.42 [1.38, 1.46]' for each parameter of `effect`."""
    prefix = f"{effect}."
    return ", ".join(f"{key[len(prefix):]} {params[key]:.3g} [{low:.3g}, {high:.3g}]"
                     for key, (low, high) in intervals.items() if key.startswith(prefix))


def file_record(flight: FlightData, role: str) -> dict[str, Any]:
    """Per analysed file: what was used, what was left out and why, what the checks found."""
    used_s = float(flight.index.shape[0] * np.median(np.diff(flight.index)) * flight.dt) if flight.index.size > 1 else 0
    return {
        "source": flight.name,
        "role": role,
        "duration_s": float(flight.t[-1]),
        "analysed_s": used_s,
        "exclusions": [e.to_json() for e in flight.exclusions],
        "warnings": list(flight.warnings),
        "thrust_calibration": flight.meta.get("thrust_calibration"),
        "reference_columns": list(flight.reference_columns),
        **flight.checks,
    }


def effect_dict(fit: FitResult) -> dict[str, dict[str, float]]:
    """{effect: {param: value}} of a fit, as `EffectsConfig` takes it (drag coefficients floored at 0)."""
    out = {}
    for name in fit.effects:
        params = fit.effect_params(name)
        if EFFECTS[name].searched and all(params[p] <= 0 for p in EFFECTS[name].searched):
            continue  # a searched parameter at its null value means the effect is off
        out[name] = params
    return out


def _rms(flights: Sequence[FlightData], res: Sequence[np.ndarray]) -> float:
    """Robust-weighted RMS residual norm [m/s^2]."""
    return float(np.sqrt(weighted_mse(flights, res))) if any(r.shape[0] for r in res) else float("nan")


def calibration_unobservable(flights: Sequence[FlightData]) -> dict[str, str]:
    """Effects a log's thrust calibration absorbs (sidecar `thrust_calibration.absorbs`), with the reason."""
    out = {}
    for flight in flights:
        calibration = flight.meta.get("thrust_calibration") or {}
        for name in calibration.get("absorbs", ()):
            out[name] = (f"{flight.name}: the thrust is calibrated so that it carries the weight in this flight's own "
                         f"steady hover ({calibration.get('description', calibration.get('method'))}), which absorbs "
                         f"a {name.replace('_', ' ')}; calibrate against something independent of the flight (a bench "
                         "thrust test, --hover-thrust) to observe it")
    return out


def diagnose(
    fit_groups: Sequence[Sequence[FlightLog]],
    holdout_groups: Sequence[Sequence[FlightLog]],
    *,
    vehicle: VehicleConfig | None = None,
    window_s: float = DEFAULT_WINDOW_S,
    alpha: float = DEFAULT_ALPHA,
    candidates: Sequence[str] | None = None,
    unanalysed: Sequence[Unanalysed] = (),
) -> Diagnosis:
    """Diagnose the gap between the nominal model and the logs (see docs/sim2real.md).

    Args:
        unanalysed: logs already found unanalysable while reading them; they are reported
            with those the preparation finds here.

    Raises:
        NoAnalysableFlightError: no fit log or no held-out log is analysable.
        FlightLogError: a log is bad input (the message names the file and the column).
    """
    roles = {u.role for u in unanalysed}
    if not (fit_groups or "fit" in roles) or not (holdout_groups or "holdout" in roles):
        raise ValueError("need at least one fit flight and one held-out flight")
    nominal = NominalModel.from_vehicle(vehicle)
    skipped = list(unanalysed)
    fit = _prepare_all(fit_groups, nominal, window_s, "fit", skipped)
    hold = _prepare_all(holdout_groups, nominal, window_s, "holdout", skipped)
    if not fit or not hold:
        raise NoAnalysableFlightError([u for u in skipped if u.role == ("holdout" if fit else "fit")] or skipped)
    absorbed = calibration_unobservable([*fit, *hold])
    selection = forward_select(fit, hold, alpha=alpha, candidates=candidates, unobservable=list(absorbed))
    nominal_params = selection.nominal.params
    final = selection.final.params
    fit_before, fit_after = residuals(fit, nominal_params), residuals(fit, final)
    hold_before, hold_after = residuals(hold, nominal_params), residuals(hold, final)
    intervals, candidate_intervals, observable, unavailable = _assess(selection, fit, hold, alpha, absorbed)
    prediction = {
        f"{h:g}s": {"before": prediction_rms(hold, nominal_params, h), "after": prediction_rms(hold, final, h)}
        for h in HORIZONS_S
    }
    floor = float(np.sqrt(np.mean([3.0 * f.noise_acceleration_m_s2**2 for f in hold])))
    return Diagnosis(
        selection=selection,
        fit_flights=fit,
        holdout_flights=hold,
        fit_before=fit_before,
        fit_after=fit_after,
        holdout_before=hold_before,
        holdout_after=hold_after,
        localization=localize([*fit, *hold], [*fit_before, *hold_before], [*fit_after, *hold_after]),
        prediction=prediction,
        noise_floor_m_s2=floor,
        unanalysed=tuple(skipped),
        intervals=intervals,
        candidate_intervals=candidate_intervals,
        observability=observable,
        unobservable=unavailable,
        consistency=holdout_consistency(fit, hold, selection.final, intervals),
    )


def _assess(
    selection: Selection, fit: Sequence[FlightData], hold: Sequence[FlightData], alpha: float,
    absorbed: dict[str, str],
) -> tuple[dict[str, tuple[float, float]], dict[str, dict[str, tuple[float, float]]], list[dict[str, Any]],
           dict[str, str]]:
    """Intervals of the selected and of every reported candidate, observability, and what cannot show at all."""
    candidate_intervals = {c.effect: parameter_intervals(fit, c.fit) for c in selection.alone}
    for alternatives in selection.alternatives:
        for alt in alternatives:
            candidate_intervals[f"step:{alt.instead_of}:{alt.score.effect}"] = parameter_intervals(fit, alt.score.fit)
    unavailable = dict(absorbed)
    for name in EFFECTS:
        reason = not_applicable_reason(name, [*fit, *hold])
        if reason is not None:
            unavailable.setdefault(name, reason)
    alternative_of = {a.score.effect: a.instead_of for alts in selection.alternatives for a in alts}
    observable = observability(fit, hold, selection.final, candidates=max(len(selection.alone), 1), alpha=alpha,
                               unavailable=unavailable, alternatives=alternative_of,
                               absorbed_by_calibration=list(absorbed))
    return parameter_intervals(fit, selection.final), candidate_intervals, observable, unavailable


def _prepare_all(
    groups: Sequence[Sequence[FlightLog]], nominal: NominalModel, window_s: float, role: str,
    skipped: list[Unanalysed],
) -> list[FlightData]:
    """Prepare every flight; unanalysable agent logs go to `skipped` (the others are still analysed)."""
    out = []
    for group in groups:
        for i, log in enumerate(group):
            neighbours = [o for j, o in enumerate(group) if j != i]
            try:
                flight = prepare_flight(log, neighbours=neighbours, nominal=nominal, window_s=window_s)
                out.append(check_flight(flight))
            except UnanalysableFlightError as error:
                skipped.append(Unanalysed(source=log.source or "<flight log>", reason=str(error), role=role))
    return out
