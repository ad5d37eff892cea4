"""Planners (DESIGN §4): one interface (`Planner`), built by name with `make_planner`."""

from gcs.planning.base import Planner, PlanningInput, PlanStatus, PlanUpdate
from gcs.planning.registry import available_planners, load_planner_config, make_planner

__all__ = [
    "PlanStatus",
    "PlanUpdate",
    "Planner",
    "PlanningInput",
    "available_planners",
    "load_planner_config",
    "make_planner",
]
