"""`diagnose`: flight logs in, the gap diagnosis out (pure: FlightLog objects in, plain data out).

Flights are groups of agent logs flown together (one group per flight; other agents of the
group are the neighbours that downwash needs). Every agent log is analysed. The result
serialises to the JSON documented in docs/sim2real.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.flightlog import FlightLog, UnanalysableFlightError
from gcs.sim2real.checks import check_flight
from gcs.sim2real.data import DEFAULT_WINDOW_S, FlightData, NominalModel, prepare_flight
from gcs.sim2real.effects import EFFECTS
from gcs.sim2real.fit import FitResult, residuals
from gcs.sim2real.localize import localize
from gcs.sim2real.predict import HORIZONS_S, prediction_rms
from gcs.sim2real.selection import DEFAULT_ALPHA, Selection, forward_select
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
            "unanalysed": [u.to_json() for u in self.unanalysed],
            "conclusion": str(self),
        }


@dataclass(frozen=True)
class Diagnosis:
    """Everything the tool found; `to_json` gives the documented JSON."""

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

    @property
    def selected(self) -> tuple[str, ...]:
        return self.selection.selected

    @property
    def params(self) -> dict[str, float]:
        return self.selection.final.params

    def effects_config(self) -> EffectsConfig:
        """The selected effects as a vehicle-config `effects` block."""
        return EffectsConfig.model_validate(effect_dict(self.selection.final))

    def to_json(self) -> dict[str, Any]:
        sel = self.selection
        return {
            "selected": [{"effect": n, "params": sel.final.effect_params(n)} for n in sel.selected],
            "candidates": [
                {
                    "effect": c.effect,
                    "params": c.fit.effect_params(c.effect),
                    "holdout_improvement": c.holdout_improvement,
                    "fit_improvement": c.fit_improvement,
                    "f_test_p": c.f_pvalue,
                    "holdout_test_p": c.holdout_pvalue,
                    "holdout_dm_p": c.dm_pvalue,
                    "significant": c.significant,
                }
                for c in sorted(sel.alone, key=lambda c: -c.holdout_improvement)
            ],
            "gap": {
                "fit": {"before": _rms(self.fit_before), "after": _rms(self.fit_after)},
                "holdout": {"before": _rms(self.holdout_before), "after": _rms(self.holdout_after)},
                "noise_floor": self.noise_floor_m_s2,
                "units": "RMS of the filtered acceleration residual [m/s^2]",
            },
            "prediction": self.prediction,
            "localization": self.localization,
            "steps": [
                [{"effect": c.effect, "holdout_improvement": c.holdout_improvement, "significant": c.significant}
                 for c in step]
                for step in sel.steps
            ],
            "unanalysed": [u.to_json() for u in self.unanalysed],
            "conclusion": self.conclusion(),
        }

    def conclusion(self) -> str:
        skipped = f" ({len(self.unanalysed)} log(s) not analysable, see unanalysed)" if self.unanalysed else ""
        if not self.selected:
            return "no significant unmodelled effect" + skipped
        before, after = _rms(self.holdout_before), _rms(self.holdout_after)
        return (
            f"selected {', '.join(self.selected)}: held-out residual RMS {before:.3f} -> {after:.3f} m/s^2" + skipped
        )

    def with_vehicle(self, vehicle: VehicleConfig) -> VehicleConfig:
        """`vehicle` with the fitted effects (replacing its `effects` block)."""
        return vehicle.with_effects(self.effects_config())


def effect_dict(fit: FitResult) -> dict[str, dict[str, float]]:
    """{effect: {param: value}} of a fit, as `EffectsConfig` takes it (drag coefficients floored at 0)."""
    out = {}
    for name in fit.effects:
        params = fit.effect_params(name)
        if EFFECTS[name].searched and all(params[p] <= 0 for p in EFFECTS[name].searched):
            continue  # a searched parameter at its null value means the effect is off
        out[name] = params
    return out


def _rms(res: Sequence[np.ndarray]) -> float:
    n = sum(r.shape[0] for r in res)
    return float(np.sqrt(sum(np.sum(r**2) for r in res) / n)) if n else float("nan")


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
    selection = forward_select(fit, hold, alpha=alpha, candidates=candidates)
    nominal_params = selection.nominal.params
    final = selection.final.params
    fit_before, fit_after = residuals(fit, nominal_params), residuals(fit, final)
    hold_before, hold_after = residuals(hold, nominal_params), residuals(hold, final)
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
    )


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
