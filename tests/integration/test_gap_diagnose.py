"""The gap tool on flights from our Simulator: it finds the effect switched on, and nothing in null flights.

A fast subset of benchmarks/gap_validation.py (a few effects + null); the tool is not told the effect.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.flightlog import write_flight_log
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.synthetic import FlightJob, effects_config, fly
from gcs.vehicle import load_vehicle

pytestmark = pytest.mark.integration

CASES = {
    "none": {},
    "rotor_drag": {"rotor_drag": {"dx": 0.35, "dy": 0.33, "dz": 0.0}},
    "thrust_scale": {"thrust_scale": {"k": 0.93}},
    "latency": {"latency": {"delay": 0.05}},
    "wind": {"wind": {"ax": 0.3, "ay": -0.2, "az": 0.0}},
}
FIT_PATTERNS = ("steps", "circle_medium")
HOLDOUT_PATTERNS = ("lemniscate", "steps")


@pytest.fixture(scope="module")
def flights():
    vehicle = load_vehicle("nuswarm")
    jobs = [
        FlightJob(p, effects_config(e) if e else None, f"{name}-{p}-{i}")
        for name, e in CASES.items()
        for i, p in enumerate(FIT_PATTERNS + HOLDOUT_PATTERNS)
    ]
    logs = fly(vehicle, jobs, rng=np.random.default_rng(7), duration_s=20.0)
    per_case = len(FIT_PATTERNS) + len(HOLDOUT_PATTERNS)
    return vehicle, {name: logs[k * per_case : (k + 1) * per_case] for k, name in enumerate(CASES)}


@pytest.mark.parametrize("name", list(CASES))
def test_finds_the_effect_switched_on(flights, name):
    vehicle, logs = flights
    groups = logs[name]
    result = diagnose(groups[: len(FIT_PATTERNS)], groups[len(FIT_PATTERNS) :], vehicle=vehicle)
    document = result.to_json()
    if name == "none":
        assert result.selected == ()
        assert document["conclusion"].startswith("no significant unmodelled effect;")  # nothing left unexplained
        status = {entry["effect"]: entry["status"] for entry in document["observability"]}
        # Steps and a 2 m/s circle would show each of these at the size that matters: absent, not unobservable.
        assert {status[e] for e in ("rotor_drag", "thrust_scale", "latency", "motor_lag", "wind")} == {"absent"}
        assert status["downwash"] == status["ground_effect"] == "unobservable"  # one agent, never below 0.5 m
        return
    assert result.selected[0] == name
    truth = CASES[name][name]
    fitted = result.selection.final.effect_params(name)
    key = {"rotor_drag": "dx", "thrust_scale": "k", "latency": "delay", "wind": "ax"}[name]
    reference = truth[key] - 1.0 if key == "k" else truth[key]
    estimate = fitted[key] - 1.0 if key == "k" else fitted[key]
    assert estimate == pytest.approx(reference, rel=0.15)
    gap = result.to_json()["gap"]["holdout"]
    assert gap["after"] < 0.5 * gap["before"]


def test_cli_writes_json_report_and_vehicle(flights, tmp_path):
    _vehicle, logs = flights
    paths = []
    for group in logs["rotor_drag"]:
        for log in group:
            paths.append(write_flight_log(tmp_path / f"{log.meta['flight']}.csv", log))
    out, report, fitted = tmp_path / "out.json", tmp_path / "report.html", tmp_path / "fitted.yaml"
    code = main(["gap", "diagnose", *map(str, paths[:2]), "--holdout", *map(str, paths[2:]), "--vehicle", "nuswarm",
                 "--json", str(out), "--report", str(report), "--write-vehicle", str(fitted)])
    assert code == 0
    document = json.loads(out.read_text())
    assert set(document) >= {"selected", "candidates", "gap", "localization"}
    assert document["selected"][0]["effect"] == "rotor_drag"
    assert {"effect", "params", "holdout_improvement", "significant"} <= set(document["candidates"][0])
    assert set(document["gap"]["holdout"]) == {"before", "after"}
    assert "data:image/png;base64," in report.read_text()
    reloaded = load_vehicle(fitted)
    assert reloaded.effects.rotor_drag is not None
    assert reloaded.effects.rotor_drag.dx == pytest.approx(0.35, rel=0.15)


def test_closed_loop_gap_shrinks_with_the_true_effects():
    vehicle = load_vehicle("nuswarm")
    effects = effects_config({"wind": {"ax": 0.5, "ay": 0.0, "az": 0.0}, "thrust_scale": {"k": 0.92}})
    # PD has no integral action, so wind and a thrust error leave offsets the nominal twin does not have.
    logs = fly(vehicle, [FlightJob("steps", effects, "cl")], rng=np.random.default_rng(3), duration_s=8.0,
               controller="pd")
    from gcs.sim2real.closed_loop import closed_loop_gap

    gap = closed_loop_gap([logs[0][0]], vehicle, effects, controller="pd")
    assert gap["after"] < 0.5 * gap["before"]
