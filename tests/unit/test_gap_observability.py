""""Nothing found" and "these flights cannot show it" are different answers (issue 14): each effect's
observability, with the smallest size the flights could reveal and the manoeuvre that would reveal more."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs.sim2real.diagnose import diagnose
from tests.unit.gap_helpers import flatness_log

pytestmark = pytest.mark.unit

DELAY_S = 0.06


def _observability(rng, kind: str, **effect) -> tuple[dict, dict[str, dict]]:
    fit = [[flatness_log(kind, rng, **effect)] for _ in range(2)]
    hold = [[flatness_log(kind, rng, **effect)]]
    document = diagnose(fit, hold).to_json()
    return document, {entry["effect"]: entry for entry in document["observability"]}


def test_a_latency_the_flights_cannot_show_is_unobservable_with_the_manoeuvre_not_absent(rng):
    """Hover barely changes the thrust, so a 60 ms command delay leaves no trace: say so, and how to see it."""
    document, entries = _observability(rng, "hover", delay_s=DELAY_S)
    assert "latency" not in {e["effect"] for e in document["selected"]}
    latency = entries["latency"]
    assert latency["status"] == "unobservable"
    assert "vertical steps" in latency["manoeuvre"]
    assert latency["needed_excitation"] > 10 * latency["excitation"]["value"]  # much more thrust rate needed
    assert "latency" in document["conclusion"] and "unobservable" in document["conclusion"]


def test_the_same_latency_is_found_where_the_flights_can_show_it(rng):
    document, entries = _observability(rng, "steps", delay_s=DELAY_S)
    assert document["selected"][0]["effect"] in ("latency", "motor_lag")  # first order, both are a delay
    low, high = document["selected"][0]["intervals"].get("delay", document["selected"][0]["intervals"].get("tau"))
    assert high > 0.03 and low < 0.07
    assert entries["latency"]["status"] in ("selected", "alternative")


def test_nothing_found_in_flights_that_would_show_it_is_absent(rng):
    document, entries = _observability(rng, "steps")
    assert document["selected"] == []
    for effect in ("latency", "motor_lag", "thrust_scale", "wind"):
        assert entries[effect]["status"] == "absent", effect
        reference = entries[effect]["reference"]
        smallest = entries[effect]["min_detectable"]
        key = next(iter(smallest))
        null = 1.0 if key == "k" else 0.0
        assert abs(smallest[key] - null) <= abs(reference[key] - null)
    assert entries["downwash"]["status"] == "unobservable" and "no other agent" in entries["downwash"]["reason"]


def test_a_thrust_scale_a_hover_calibration_absorbs_is_unobservable_not_a_candidate(rng):
    calibrated = {"method": "steady_hover", "hover_thrust": 0.5, "absorbs": ["thrust_scale"],
                  "description": "hover thrust 0.500 over 10 s of steady hover"}
    logs = [flatness_log(kind, rng) for kind in ("steps", "circle", "steps")]
    logs = [replace(log, meta={**log.meta, "thrust_calibration": calibrated}) for log in logs]
    document = diagnose([[logs[0]], [logs[1]]], [[logs[2]]]).to_json()
    assert "thrust_scale" not in {c["effect"] for c in document["candidates"]}
    [entry] = [o for o in document["observability"] if o["effect"] == "thrust_scale"]
    assert entry["status"] == "unobservable" and "steady hover" in entry["reason"] and entry["manoeuvre"] is None
    assert document["files"][0]["thrust_calibration"]["method"] == "steady_hover"
