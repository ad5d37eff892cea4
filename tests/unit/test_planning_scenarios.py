"""Reproductions on the full simulator: Gestelt-like forest (pipeline + RPT) and PD-shapes (shapes + PD)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.config_files import ConfigError
from gcs.headless.scenario import run_scenario
from gcs.headless.scenario_file import available_scenarios, load_scenario
from gcs.headless.scenario_report import compute_metrics

pytestmark = pytest.mark.unit


@pytest.mark.slow
@pytest.mark.parametrize("name", ["forest_6_agents_1p5", "forest_6_agents_3p0"])
def test_forest_all_reach_without_collisions(name):
    metrics = compute_metrics(run_scenario(load_scenario(name)))
    assert metrics["all_reached"], [a["final_status"] for a in metrics["per_agent"]]
    assert metrics["total_collisions"] == 0
    assert metrics["min_obstacle_clearance_m"] > 0.0


@pytest.mark.slow
def test_shapes_fly_and_return_home_apart():
    spec = load_scenario("shapes_5_agents")
    run = run_scenario(spec)
    metrics = compute_metrics(run)
    assert metrics["all_reached"]  # every agent flew its shape and is home (REACHED) within 28 s
    assert metrics["min_inter_agent_distance_m"] >= 0.5  # the planner's safety distance
    np.testing.assert_allclose(run.position[-1], spec.start_positions(), atol=0.15)
    assert np.max(np.linalg.norm(run.position - spec.start_positions(), axis=-1)) > 7.0  # they did leave


def test_every_shipped_scenario_validates():
    for name in available_scenarios():
        spec = load_scenario(name)
        assert spec.start_positions().shape == (spec.count, 3)


def test_scenario_errors_name_the_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nworld: forest\ncount: 2\nstarts: {points_m: [[0, 0, 1]]}\nduration_s: 1\n")
    with pytest.raises(ConfigError, match="points_m has 1 rows but count is 2"):
        load_scenario(bad)


def test_cli_writes_metrics_and_png(tmp_path, capsys):
    assert main(["scenario", "run", "epfl_pillar_table5", "--out", str(tmp_path), "--quiet"]) == 0
    metrics = json.loads((tmp_path / "epfl_pillar_table5_metrics.json").read_text())
    assert (tmp_path / "epfl_pillar_table5_top_view.png").stat().st_size > 10_000
    assert len(metrics["per_agent"]) == 3 and metrics["planner_timing"]["update"]["calls"] == 400
    assert {"reached_goal", "time_to_goal_s", "path_length_m", "min_obstacle_clearance_m",
            "min_inter_agent_distance_m", "collisions"} <= set(metrics["per_agent"][0])  # fmt: skip
    assert "wrote" in capsys.readouterr().out
