"""Shared pieces of the planner config models (pydantic at the file edge, STYLE 7-8)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(gt=0.0, lt=1.0, allow_inf_nan=False)]


class ConfigPart(BaseModel):
    """Base of nested parts of planner configs: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class PlannerConfig(BaseModel):
    """Base of every planner config: unknown keys are errors, values are immutable.

    Attributes:
        planner: the registered planner name this file configures.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    planner: str
