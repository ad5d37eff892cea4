"""The server's reference table (`PlanTable`) carries every field of the planner's references, jerk included."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.planning.registry import make_planner
from gcs.station.planner_runner import tabulate
from gcs.types import TrajectorySample
from gcs.virtual_world.world_file import load_world
from tests.unit.planning_helpers import planning_inputs

pytestmark = pytest.mark.unit

CONTROL_DT_S = 0.02
STARTS_M = [[-9.0, -6.0, 1.5], [-9.0, 6.0, 1.5]]
GOALS_M = [[9.0, 6.0, 1.5], [9.0, -6.0, 1.5]]


def assert_same_references(got: TrajectorySample, expected: TrajectorySample) -> None:
    for name in TrajectorySample.field_names():
        np.testing.assert_allclose(getattr(got, name), getattr(expected, name), rtol=1e-9, atol=1e-9, err_msg=name)


def test_the_table_gives_the_planners_references_at_its_sample_times():
    planner = make_planner("pipeline", load_world("forest"), count=2)
    planner.update(planning_inputs(0.0, STARTS_M, GOALS_M))
    steps = 151
    table = tabulate(planner, 0.0, CONTROL_DT_S, steps, 2)
    assert table.reference.jerk.shape == (steps, 2, 3)
    jerk_seen = 0.0
    for k in range(steps - 1):
        t = k * CONTROL_DT_S
        exact = planner.sample(t)
        assert_same_references(table.sample(t), exact)
        jerk_seen = max(jerk_seen, float(np.abs(exact.jerk).max()))
    assert jerk_seen > 1.0  # the plan has a jerk for RPT's body-rate feed-forward [m/s^3]


def test_between_samples_every_field_is_interpolated():
    planner = make_planner("pipeline", load_world("forest"), count=2)
    planner.update(planning_inputs(0.0, STARTS_M, GOALS_M))
    table = tabulate(planner, 0.0, 2 * CONTROL_DT_S, 40, 2)
    middle = table.sample(CONTROL_DT_S * 5)  # halfway between samples 2 and 3
    for name in TrajectorySample.field_names():
        halfway = 0.5 * (getattr(table.reference, name)[2] + getattr(table.reference, name)[3])
        np.testing.assert_allclose(getattr(middle, name), halfway, err_msg=name)
