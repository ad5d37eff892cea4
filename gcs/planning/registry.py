"""Planners by name, configured from `configs/planners/<name>.yaml` (STYLE 4, 8).

The operator server and the scenario runner build planners only through `make_planner`,
so a new planner is one module plus one entry here and one config file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from gcs.config_files import load_component_config
from gcs.planning.apf3d import Apf3dConfig, Apf3dPlanner
from gcs.planning.base import Planner
from gcs.planning.config import PlannerConfig
from gcs.planning.olfati_saber import OlfatiSaberConfig, OlfatiSaberPlanner
from gcs.planning.pipeline import PipelineConfig, PipelinePlanner
from gcs.planning.reynolds import ReynoldsConfig, ReynoldsPlanner
from gcs.planning.shapes import ShapesConfig, ShapesPlanner
from gcs.virtual_world.world import World

DEFAULT_PLANNER = "pipeline"
PLANNER_CONFIG_KIND = "planners"

PlannerFactory = Callable[..., Planner]
"""Called as factory(world, config, count=N, seed=S)."""

_REGISTRY: dict[str, tuple[type[PlannerConfig], PlannerFactory]] = {
    "pipeline": (PipelineConfig, PipelinePlanner),
    "olfati_saber": (OlfatiSaberConfig, OlfatiSaberPlanner),
    "reynolds": (ReynoldsConfig, ReynoldsPlanner),
    "apf3d": (Apf3dConfig, Apf3dPlanner),
    "shapes": (ShapesConfig, ShapesPlanner),
}


def available_planners() -> list[str]:
    """Names accepted by `make_planner`, the default first."""
    return [DEFAULT_PLANNER, *sorted(n for n in _REGISTRY if n != DEFAULT_PLANNER)]


def _entry(name: str) -> tuple[type[PlannerConfig], PlannerFactory]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown planner {name!r}; available: {', '.join(available_planners())}")
    return _REGISTRY[name]


def load_planner_config(name: str, config: str | Path | Mapping[str, Any] | None = None) -> PlannerConfig:
    """The validated parameters of planner `name`.

    Args:
        name: a registered planner.
        config: None for the shipped `configs/planners/<name>.yaml`; a preset name or a file
            path; or a mapping of fields (validated the same way, missing fields take defaults).

    Raises:
        ConfigError: naming the file (or "<name> planner config"), the field and the reason.
    """
    model, _ = _entry(name)
    return load_component_config(model, config, kind=PLANNER_CONFIG_KIND, name=name, field="planner")


def make_planner(
    name: str,
    world: World,
    config: str | Path | Mapping[str, Any] | None = None,
    *,
    count: int,
    seed: int = 0,
) -> Planner:
    """A planner `name` (see `available_planners`) for `count` agents in `world`.

    Args:
        name: "pipeline" (default for obstacle fields), "olfati_saber", "reynolds", "apf3d", "shapes".
        world: the virtual world the agents fly in.
        config: see `load_planner_config`.
        count: number of agents N (arrays passed to update/sample have N rows).
        seed: seed of the planner's random generator (where it has one).
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    _, factory = _entry(name)
    return factory(world, load_planner_config(name, config), count=count, seed=seed)
