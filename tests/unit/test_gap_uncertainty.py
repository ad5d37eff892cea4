"""Every parameter comes with a confidence interval; effects the flights cannot separate are reported as
alternatives with the manoeuvre that would separate them (issue 14)."""

from __future__ import annotations

import pytest

from gcs.sim2real.data import prepare_flight
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.fit import fit_effects
from gcs.sim2real.report import write_report
from gcs.sim2real.uncertainty import parameter_intervals
from tests.unit.gap_helpers import flatness_log

pytestmark = pytest.mark.unit


def _intervals_of(document: dict) -> list[tuple[str, dict, dict]]:
    out = [(e["effect"], e["params"], e["intervals"]) for e in document["selected"]]
    out += [(c["effect"], c["params"], c["intervals"]) for c in document["candidates"]]
    out += [(a["effect"], a["params"], a["intervals"]) for a in document["alternatives"]]
    return out


def test_every_parameter_in_the_json_has_an_interval_and_the_truth_lies_in_the_selected_ones(rng):
    fit = [[flatness_log(kind, rng, drag_1_s=0.4)] for kind in ("circle", "sway")]
    hold = [[flatness_log("circle", rng, drag_1_s=0.4)]]
    document = diagnose(fit, hold).to_json()
    assert document["selected"][0]["effect"] == "rotor_drag"
    for effect, params, intervals in _intervals_of(document):
        assert set(intervals) == set(params), effect
        for name, value in params.items():
            low, high = intervals[name]
            assert low <= value <= high, (effect, name)
    interval = document["selected"][0]["intervals"]
    for axis in ("dx", "dy", "dz"):  # linear world-frame drag is the same in every body axis
        assert interval[axis][0] <= 0.4 <= interval[axis][1]
    assert interval["dx"][1] - interval["dx"][0] < 0.1  # fast horizontal flight pins the horizontal drag ...
    assert interval["dz"][1] - interval["dz"][0] > interval["dx"][1] - interval["dx"][0]  # ... a slow climb less


def test_the_interval_narrows_with_more_flights_and_widens_with_noisier_ones(rng):
    def width(flights: int, noise_m: float) -> float:
        data = [prepare_flight(flatness_log("circle", rng, drag_1_s=0.4, noise_m=noise_m)) for _ in range(flights)]
        fit = fit_effects(data, ("rotor_drag",))
        low, high = parameter_intervals(data, fit)["rotor_drag.dx"]
        return high - low

    one, four, noisy = width(1, 1e-3), width(4, 1e-3), width(1, 4e-3)
    assert four < 0.7 * one
    assert noisy > 2.0 * one


def test_two_effects_the_flights_cannot_separate_are_both_shown(rng, tmp_path):
    """Level hover: a 10 % thrust scale and a constant upward force of 0.98 m/s^2 leave the same trace."""
    fit = [[flatness_log("hover", rng, thrust_scale=1.1)] for _ in range(2)]
    hold = [[flatness_log("hover", rng, thrust_scale=1.1)]]
    result = diagnose(fit, hold)
    document = result.to_json()
    chosen = document["selected"][0]["effect"]
    assert chosen in ("thrust_scale", "wind")
    other = ({"thrust_scale", "wind"} - {chosen}).pop()
    [alternative] = [a for a in document["alternatives"] if a["effect"] == other]
    assert alternative["instead_of"] == chosen
    assert alternative["holdout_improvement"] > 0.9
    assert "tilted" in alternative["separating_manoeuvre"]
    assert set(alternative["intervals"]) == set(alternative["params"])
    assert f"cannot separate {chosen} from {other}" in document["conclusion"]
    status = {o["effect"]: o["status"] for o in document["observability"]}
    assert status[other] == "alternative"
    html = write_report(tmp_path / "report.html", result).read_text()  # the report shows both, with intervals
    assert "Alternatives: effects the held-out flights cannot tell from the selected ones" in html
    assert alternative["separating_manoeuvre"] in html and "Could these flights show it?" in html
    low, high = document["selected"][0]["intervals"][next(iter(document["selected"][0]["params"]))]
    assert f"[{low:.4g}, {high:.4g}]" in html


def test_effects_tilted_fast_flight_separates_are_not_alternatives(rng):
    fit = [[flatness_log(kind, rng, thrust_scale=1.1)] for kind in ("circle", "steps")]
    hold = [[flatness_log("circle", rng, thrust_scale=1.1)]]
    document = diagnose(fit, hold).to_json()
    assert document["selected"][0]["effect"] == "thrust_scale"
    assert "wind" not in {a["effect"] for a in document["alternatives"]}
    k = document["selected"][0]
    assert k["intervals"]["k"][0] <= 1.1 <= k["intervals"]["k"][1]
