"""The server and the headless runner give the controller the same references for the same plan (issue 16).

Headless (`gcs scenario`, `InlinePlannerRunner`): the controller gets `planner.sample(t)`. Server
(`gcs up`): the planner runs in its own process and the station samples the table of references
it sent back (`ProcessPlannerRunner.sample` -> `PlanTable.sample`). Same plan, same control
ticks: every field the same, the jerk of RPT's body-rate feed-forward included.
"""

from __future__ import annotations

import functools
import time

import numpy as np
import pytest

from gcs.planning.registry import make_planner
from gcs.station.planner_runner import InlinePlannerRunner, ProcessPlannerRunner
from gcs.types import TrajectorySample
from gcs.virtual_world.world_file import load_world
from tests.unit.planning_helpers import planning_inputs

pytestmark = pytest.mark.integration

CONTROL_DT_S = 0.02
STARTS_M = [[-9.0, -6.0, 1.5], [-9.0, 6.0, 1.5]]
GOALS_M = [[9.0, 6.0, 1.5], [9.0, -6.0, 1.5]]
RESULT_TIMEOUT_S = 60.0


def _planned(runner: InlinePlannerRunner | ProcessPlannerRunner) -> None:
    runner.submit(planning_inputs(0.0, STARTS_M, GOALS_M))
    deadline = time.monotonic() + RESULT_TIMEOUT_S
    result = runner.poll()
    while result is None and time.monotonic() < deadline:
        time.sleep(0.01)
        result = runner.poll()
    assert result is not None and not isinstance(result, BaseException), result


def test_server_and_headless_references_match_jerk_included():
    world = load_world("forest")
    headless = InlinePlannerRunner(make_planner("pipeline", world, count=2))
    maker = functools.partial(make_planner, "pipeline", world, count=2)
    server = ProcessPlannerRunner(maker, control_dt_s=CONTROL_DT_S, horizon_s=3.0, update_budget_s=None)
    try:
        _planned(headless)
        _planned(server)
        ticks = [k * CONTROL_DT_S for k in range(150)]
        got = TrajectorySample.stack([server.sample(t) for t in ticks])
        expected = TrajectorySample.stack([headless.sample(t) for t in ticks])
    finally:
        server.close()
    for name in TrajectorySample.field_names():
        np.testing.assert_allclose(getattr(got, name), getattr(expected, name), rtol=1e-9, atol=1e-9, err_msg=name)
    assert np.abs(expected.jerk).max() > 1.0  # [m/s^3]: a feed-forward the server used to send as zeros
