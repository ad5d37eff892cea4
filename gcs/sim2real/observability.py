"""Could these flights show an effect at the size that matters? "Absent" and "unobservable" are different answers.

For each effect that was not selected, the signal it would add at a reference size (`PROBES`,
the size worth modelling on a small multirotor) is computed on the flights, on top of the
selected model: Delta = filtered(model(selected + effect at reference) - model(selected)). On the
fit flights its part that the selected effects cannot absorb is kept (projection orthogonal to
the fitted model's Jacobian); on the held-out flights all of it. An effect of that size would
have been selected if its energy E, against the residual RSS left by the selected model, passes
the selection's three tests (docs/sim2real.md §4) with 80 % power:

- F-test on the fit flights: E_fit / RSS_fit >= lambda / (n_eff,fit - p),
- held-out likelihood ratio: E_hold / RSS_hold >= lambda / n_eff,hold,
- practical threshold: E_hold / (RSS_hold + E_hold) >= MIN_HOLDOUT_IMPROVEMENT,

with lambda = (z_{1 - alpha/K} + z_{0.8})^2. The energy grows as size^(2 q) (q = 1 for every effect
but ground effect, whose thrust factor grows with r^2), so the smallest detectable size is
reference x (needed / available)^(1 / 2q). At or below the reference size: **absent** (the flights
would have shown it); above: **unobservable**, with the manoeuvre that would reveal it and how
much more of the relevant excitation (thrust rate, speed, ...) it would take. Effects the data
cannot carry at all (downwash without other agents, ground effect without low flight or without a
height above the ground, a thrust scale under a hover calibration) are unobservable with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import norm

from gcs.sim2real.data import FlightData
from gcs.sim2real.effects import NULL_VALUES, model_acceleration
from gcs.sim2real.fit import FitResult, residuals
from gcs.sim2real.selection import MIN_HOLDOUT_IMPROVEMENT, effective_samples
from gcs.sim2real.uncertainty import linearise

POWER = 0.8
"""Probability with which an effect of the minimum detectable size would pass each test."""
MAX_REPORTED_FACTOR = 10.0
"""Beyond this many times the reference size the smallest detectable size is not worth a number."""
HOLDOUT_MISMATCH_RATIO = 3.0
"""A held-out residual RMS this many times the fit flights' means the held-out flights are unlike the fit flights:
the held-out tests then limit what can be confirmed, and the statements say so."""


@dataclass(frozen=True)
class Probe:
    """How an effect is probed: its reference size, how its energy scales, and what excites it.

    Attributes:
        reference: parameters at the size that matters ('effect.param' -> value).
        exponent: the effect's signal grows as size^exponent.
        excitation: (name, unit, function of the fit flights -> value) of what makes the effect show.
        manoeuvre: how to fly to reveal it.
    """

    reference: dict[str, float]
    exponent: float
    excitation: tuple[str, str, Callable[[Sequence[FlightData]], float]]
    manoeuvre: str


def _rms(values: list[np.ndarray]) -> float:
    stacked = np.concatenate(values) if values else np.zeros(1)
    return float(np.sqrt(np.mean(stacked**2)))


def thrust_rate_rms(flights: Sequence[FlightData]) -> float:
    """RMS of d(T/m)/dt at the evaluation points [m/s^3]: what lag and latency act on."""
    return _rms([np.gradient(f.thrust / f.mass, f.dt)[f.index] for f in flights])


def horizontal_speed_rms(flights: Sequence[FlightData]) -> float:
    """RMS horizontal speed at the evaluation points [m/s]."""
    return _rms([np.linalg.norm(f.velocity[f.index, :2], axis=1) for f in flights])


def speed_rms(flights: Sequence[FlightData]) -> float:
    return _rms([np.linalg.norm(f.velocity[f.index], axis=1) for f in flights])


def thrust_variation_rms(flights: Sequence[FlightData]) -> float:
    """RMS of the thrust acceleration vector R e3 T/m about its mean [m/s^2] (tilt and thrust changes)."""
    values = []
    for f in flights:
        u = f.rotation[f.index, :, 2] * (f.thrust[f.index] / f.mass)[:, None]
        values.append(np.linalg.norm(u - u.mean(axis=0), axis=1))
    return _rms(values)


def flight_seconds(flights: Sequence[FlightData]) -> float:
    return float(max((f.t[f.index[-1]] - f.t[f.index[0]] for f in flights), default=0.0))


def lowest_height(flights: Sequence[FlightData]) -> float:
    return float(min((np.min(f.height[f.index]) for f in flights), default=math.inf))


PROBES: dict[str, Probe] = {
    "rotor_drag": Probe({"rotor_drag.dx": 0.1, "rotor_drag.dy": 0.1, "rotor_drag.dz": 0.0}, 1.0,
                        ("RMS horizontal speed", "m/s", horizontal_speed_rms),
                        "fly faster (circles or straight legs at several speeds)"),
    "quadratic_drag": Probe({"quadratic_drag.c": 0.02}, 1.0, ("RMS speed", "m/s", speed_rms),
                            "fly faster, at several speeds (the drag grows with the speed squared)"),
    "thrust_scale": Probe({"thrust_scale.k": 1.03}, 1.0,
                          ("RMS thrust-acceleration variation", "m/s^2", thrust_variation_rms),
                          "fly tilted at speed and with vertical accelerations (a thrust scale grows with the "
                          "thrust along the body axis, a vertical wind does not)"),
    "motor_lag": Probe({"motor_lag.tau": 0.03}, 1.0, ("RMS thrust rate d(T/m)/dt", "m/s^3", thrust_rate_rms),
                       "brisk thrust changes: vertical steps, fast climbs and stops"),
    "latency": Probe({"latency.delay": 0.02}, 1.0, ("RMS thrust rate d(T/m)/dt", "m/s^3", thrust_rate_rms),
                     "brisk thrust changes: vertical steps, fast climbs and stops"),
    "ground_effect": Probe({"ground_effect.rotor_radius": 0.05}, 2.0, ("lowest height", "m", lowest_height),
                           "hover and pass within two rotor radii of the ground"),
    "wind": Probe({"wind.ax": 0.1, "wind.ay": 0.0, "wind.az": 0.0}, 1.0, ("flight time", "s", flight_seconds),
                  "any steady flight (a constant force shows in hover)"),
    "battery_sag": Probe({"battery_sag.rate": 1e-3}, 1.0, ("flight time", "s", flight_seconds),
                         "fly longer (the sag grows with the time flown)"),
    "downwash": Probe({"downwash.peak_acceleration_m_s2": 0.5, "downwash.width_m": 0.2, "downwash.decay_length_m": 1.0},
                      1.0, ("flight time", "s", flight_seconds), "fly below another agent at small lateral distance"),
}
"""Reference sizes: the smallest size worth modelling on a small multirotor (0.1 1/s rotor drag, a 3 % thrust
error, 30 ms motor lag, 20 ms latency, 0.1 m/s^2 constant force, 0.1 %/s battery sag, ...)."""
LINEAR_EXCITATION = {"rotor_drag", "motor_lag", "latency", "thrust_scale"}
"""Effects whose signal is proportional to their excitation measure (so the needed excitation can be given)."""
SQUARE_EXCITATION = {"quadratic_drag"}
"""Effects whose signal grows with the square of their excitation measure."""


def reference_signal(flight: FlightData, base: dict[str, float], reference: dict[str, float]) -> np.ndarray:
    """Filtered acceleration (M, 3) the reference-size effect adds on top of the model `base`."""
    return flight.filtered(model_acceleration(flight, {**base, **reference}) - model_acceleration(flight, base))


def _energies(
    fit_flights: Sequence[FlightData], holdout_flights: Sequence[FlightData], final: FitResult, probe: Probe,
    projector: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[float, float, float]:
    """(E_fit projected off the fitted model, E_fit whole, E_hold) of the reference-size signal (module doc)."""
    parts = [(reference_signal(f, final.params, probe.reference) * np.sqrt(f.weight)[:, None]).reshape(-1)
             for f in fit_flights]
    whole = np.concatenate(parts)
    x = whole
    if projector is not None:
        jacobian, pseudo = projector
        x = whole - jacobian @ (pseudo @ whole)
    held = sum(float(np.sum(f.weight[:, None] * reference_signal(f, final.params, probe.reference) ** 2))
               for f in holdout_flights)
    return float(x @ x), float(whole @ whole), held


def _weighted_rss(flights: Sequence[FlightData], params: dict[str, float]) -> float:
    return float(sum(np.sum(f.weight[:, None] * r**2) for f, r in zip(flights, residuals(flights, params),
                                                                       strict=True)))


def observability(
    fit_flights: Sequence[FlightData],
    holdout_flights: Sequence[FlightData],
    final: FitResult,
    *,
    candidates: int,
    alpha: float,
    unavailable: dict[str, str],
    alternatives: dict[str, str],
    absorbed_by_calibration: Sequence[str] = (),
) -> list[dict[str, Any]]:
    """One entry per effect of the library (module doc): status, minimum detectable size, manoeuvre.

    Args:
        candidates: K of the Bonferroni split.
        alpha: the selection's family-wise level.
        unavailable: effect -> why the data cannot carry it at all.
        alternatives: effect -> the selected effect it is an alternative of.
        absorbed_by_calibration: effects of `unavailable` that no manoeuvre reveals (the thrust calibration
            absorbs them), so no manoeuvre is suggested.
    """
    lam = (norm.ppf(1.0 - alpha / max(candidates, 1)) + norm.ppf(POWER)) ** 2
    n_fit, n_hold = effective_samples(fit_flights), effective_samples(holdout_flights)
    rss_fit, rss_hold = _weighted_rss(fit_flights, final.params), _weighted_rss(holdout_flights, final.params)
    projector: tuple[np.ndarray, np.ndarray] | None = None
    if final.effects:
        jacobian = linearise(fit_flights, final).jacobian
        projector = (jacobian, np.linalg.pinv(jacobian))
    mismatch = ""
    ratio = math.sqrt((rss_hold / max(n_hold, 1.0)) / max(rss_fit / max(n_fit, 1.0), 1e-30))
    if ratio > HOLDOUT_MISMATCH_RATIO:
        mismatch = (f" (limited by the held-out flights: their residual is {ratio:.0f} x the fit flights', they are "
                    "unlike the fit flights, so no effect can be confirmed on them)")
    # The excitation reported is the fit flights' unless the held-out flights are what falls short (below).
    needed_fit = lam / max(n_fit - final.parameter_count - 1, 1.0)
    needed_hold = max(lam / max(n_hold, 1.0), MIN_HOLDOUT_IMPROVEMENT / (1.0 - MIN_HOLDOUT_IMPROVEMENT))
    out = []
    for name, probe in PROBES.items():
        entry: dict[str, Any] = {"effect": name, "reference": _short(name, probe.reference)}
        label, unit, measure = probe.excitation
        value = measure(fit_flights)
        entry["excitation"] = {"name": label, "unit": unit, "value": value}
        if name in final.effects:
            out.append({**entry, "status": "selected", "statement": f"{name} selected"})
            continue
        if name in unavailable:
            reveal = "" if name in absorbed_by_calibration else f"; to reveal it: {probe.manoeuvre}"
            out.append({**entry, "status": "unobservable", "reason": unavailable[name],
                        "manoeuvre": None if name in absorbed_by_calibration else probe.manoeuvre,
                        "statement": f"{name}: unobservable, {unavailable[name]}{reveal}"})
            continue
        e_fit, e_whole, e_hold = _energies(fit_flights, holdout_flights, final, probe, projector)
        factor = _size_factor(e_fit, e_hold, rss_fit, rss_hold, needed_fit, needed_hold, probe.exponent)
        unprojected = _size_factor(e_whole, e_hold, rss_fit, rss_hold, needed_fit, needed_hold, probe.exponent)
        minimum = {key: _scaled(key, value_, factor) for key, value_ in probe.reference.items()
                   if key.split(".", 1)[1] in _size_keys(name)}
        entry["min_detectable"] = _short(name, minimum) if factor <= MAX_REPORTED_FACTOR else None
        if name in alternatives:
            out.append({**entry, "status": "alternative", "statement": (
                f"{name}: explains the held-out flights about as well as {alternatives[name]}; these flights "
                f"cannot separate them")})
            continue
        if factor > 1.0 >= unprojected:
            out.append({**entry, "status": "absorbed", "manoeuvre": probe.manoeuvre, "statement": (
                f"{name}: in these flights its signature is almost that of the selected "
                f"{', '.join(final.effects)}, which absorb it: they cannot tell it apart (an effect of "
                f"{_describe(probe.reference, _size_keys(name))} would show alone); to separate: "
                f"{'; '.join(separating_manoeuvre(name, s) for s in final.effects)}")})
            continue
        if factor <= 1.0:
            out.append({**entry, "status": "absent", "statement": (
                f"{name}: absent at the size that matters (these flights would show {_describe(minimum)} or more, "
                f"the reference is {_describe(probe.reference, _size_keys(name))})")})
            continue
        fit_side = _size_factor(e_fit, math.inf, rss_fit, 1.0, needed_fit, 0.0, probe.exponent)
        limited_by = "fit flights" if fit_side >= factor else "held-out flights"
        if limited_by == "held-out flights":  # the excitation that falls short is the held-out flights'
            value = measure(holdout_flights)
            entry["excitation"]["value"] = value
        note = mismatch if mismatch and limited_by == "held-out flights" else f" (limited by the {limited_by})"
        out.append({**entry, "status": "unobservable", "manoeuvre": probe.manoeuvre, "limited_by": limited_by,
                    "needed_excitation": _needed(name, value, factor),
                    "statement": _unobservable_statement(name, probe, minimum, value, factor) + note})
    return out


def _size_factor(
    e_fit: float, e_hold: float, rss_fit: float, rss_hold: float, needed_fit: float, needed_hold: float,
    exponent: float,
) -> float:
    """Minimum detectable size over the reference size (module doc): > 1 means unobservable at the reference."""
    shortfall = max(needed_fit / max(e_fit / max(rss_fit, 1e-30), 1e-30),
                    needed_hold / max(e_hold / max(rss_hold, 1e-30), 1e-30))
    return float(shortfall ** (1.0 / (2.0 * exponent)))


def _scaled(key: str, reference: float, factor: float) -> float:
    """The parameter value whose distance from "absent" is `factor` times that of `reference` (k is 1 when absent)."""
    null = NULL_VALUES.get(key.split(".", 1)[1], 0.0)
    return null + (reference - null) * factor


def _size_keys(name: str) -> tuple[str, ...]:
    """The parameters that carry an effect's size (the shape parameters of downwash do not)."""
    return {"downwash": ("peak_acceleration_m_s2",), "wind": ("ax",), "rotor_drag": ("dx", "dy")}.get(
        name, tuple(k.split(".", 1)[1] for k in PROBES[name].reference))


def _short(name: str, params: dict[str, float]) -> dict[str, float]:
    return {key.split(".", 1)[1]: value for key, value in params.items()}


def _describe(params: dict[str, float], keys: Sequence[str] | None = None) -> str:
    items = [(key.split(".", 1)[1], value) for key, value in params.items()
             if keys is None or key.split(".", 1)[1] in keys]
    return ", ".join(f"|k - 1| = {abs(value - 1.0):.3g}" if key == "k" else f"{key} = {value:.3g}"
                     for key, value in items)


def _needed(name: str, value: float, factor: float) -> float | None:
    if name in LINEAR_EXCITATION:
        return value * factor
    if name in SQUARE_EXCITATION:
        return value * math.sqrt(factor)
    return None


def _unobservable_statement(name: str, probe: Probe, minimum: dict[str, float], value: float, factor: float) -> str:
    label, unit, _ = probe.excitation
    needed = _needed(name, value, factor)
    more = f"; it needs {label} of about {needed:.3g} {unit} (these flights: {value:.3g})" if needed is not None else ""
    reveal = (f"only {_describe(minimum)} or more" if factor <= MAX_REPORTED_FACTOR
              else f"nothing below {MAX_REPORTED_FACTOR:g} x that size")
    return (f"{name}: unobservable at the size that matters ({_describe(probe.reference, _size_keys(name))}): these "
            f"flights reveal {reveal}; to reveal it: {probe.manoeuvre}{more}")


SEPARATING_MANOEUVRES: dict[frozenset[str], str] = {
    frozenset({"thrust_scale", "wind"}): "fly tilted at 2 m/s or more and with vertical accelerations: a thrust scale "
    "acts along the body axis and grows with the thrust, a vertical wind is constant along world z",
    frozenset({"thrust_scale", "battery_sag"}): "fly longer, or repeat one manoeuvre early and late in the flight: "
    "battery sag grows with time, a thrust scale does not",
    frozenset({"wind", "battery_sag"}): "fly longer, or repeat one manoeuvre early and late in the flight: battery sag "
    "grows with time and with the thrust, a wind does neither",
    frozenset({"rotor_drag", "quadratic_drag"}): "fly at several speeds (1, 2 and 3 m/s): rotor drag grows linearly "
    "with the speed, quadratic drag with its square",
    frozenset({"rotor_drag", "wind"}): "fly in several directions (a circle): drag opposes the velocity, a wind is "
    "fixed in the world",
    frozenset({"quadratic_drag", "wind"}): "fly in several directions (a circle): drag opposes the velocity, a wind "
    "is fixed in the world",
    frozenset({"latency", "motor_lag"}): "step inputs (vertical steps): a motor lag attenuates and delays the "
    "thrust, a latency only delays it",
    frozenset({"ground_effect", "thrust_scale"}): "fly at several heights within a few rotor radii of the ground: "
    "ground effect grows as 1/z^2, a thrust scale does not depend on height",
    frozenset({"ground_effect", "wind"}): "fly at several heights within a few rotor radii of the ground: ground "
    "effect grows as 1/z^2, a wind does not depend on height",
}
"""The manoeuvre that separates two effects the tool commonly confuses (docs/sim2real.md §3)."""


def separating_manoeuvre(first: str, second: str) -> str:
    """How to fly so that `first` and `second` leave different signatures."""
    known = SEPARATING_MANOEUVRES.get(frozenset({first, second}))
    if known is not None:
        return known
    return f"fly what reveals each: {first}: {PROBES[first].manoeuvre}; {second}: {PROBES[second].manoeuvre}"
