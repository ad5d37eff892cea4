"""Planners by name, configured from `configs/planners/<name>.yaml` (STYLE 4, 8).

The operator server and the scenario runner build planners only through `make_planner`,
so a new planner is one module plus one entry here and one config file.
"""

from __future__ import annotations

from collections.abc import Callable

from gcs.planning.apf3d import Apf3dConfig, Apf3dPlanner
from gcs.planning.base import Planner
from gcs.planning.config import PlannerConfig
from gcs.planning.olfati_saber import OlfatiSaberConfig, OlfatiSaberPlanner
from gcs.planning.pipeline import PipelinePlanner
from gcs.planning.pipeline_config import PipelineConfig
from gcs.planning.reynolds import ReynoldsConfig, ReynoldsPlanner
from gcs.planning.shapes import ShapesConfig, ShapesPlanner
from gcs.registry import ConfigSource, Registry
from gcs.virtual_world.world import World

DEFAULT_PLANNER = "pipeline"

PlannerFactory = Callable[..., Planner]
"""Called as factory(world, config, count=N, seed=S)."""

PLANNERS: Registry[PlannerConfig, PlannerFactory] = Registry(
    kind="planners",
    field="planner",
    default=DEFAULT_PLANNER,
    entries={
        "pipeline": (PipelineConfig, PipelinePlanner),
        "olfati_saber": (OlfatiSaberConfig, OlfatiSaberPlanner),
        "reynolds": (ReynoldsConfig, ReynoldsPlanner),
        "apf3d": (Apf3dConfig, Apf3dPlanner),
        "shapes": (ShapesConfig, ShapesPlanner),
    },
)


def available_planners() -> list[str]:
    """Names accepted by `make_planner`, the default first."""
    return PLANNERS.available()


def load_planner_config(name: str, config: ConfigSource = None) -> PlannerConfig:
    """The validated parameters of planner `name`.

    Args:
        name: a registered planner.
        config: None for the shipped `configs/planners/<name>.yaml`; a preset name or a file
            path; or a mapping of fields (validated the same way, missing fields take defaults).

    Raises:
        ConfigError: naming the file (or "<name> planner config"), the field and the reason.
    """
    return PLANNERS.load_config(name, config)


def make_planner(name: str, world: World, config: ConfigSource = None, *, count: int, seed: int = 0) -> Planner:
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
    factory = PLANNERS.factory(name)
    return factory(world, load_planner_config(name, config), count=count, seed=seed)
