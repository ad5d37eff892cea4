"""Components chosen by name (STYLE 4, 8): each name with its config model and its factory.

One `Registry` per kind of component (planners, controllers): the names it accepts (the default
first), the factory of each, and the validated config of each from `configs/<kind>/<name>.yaml`,
a preset, a file or a mapping, with errors naming the file, the field and the reason
(`gcs.config_files.load_component_config`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

from pydantic import BaseModel

from gcs.config_files import load_component_config

ConfigT = TypeVar("ConfigT", bound=BaseModel)
FactoryT = TypeVar("FactoryT")

ConfigSource = str | Path | Mapping[str, Any] | None
"""None for the shipped config of the component, a preset name or a file path, or a mapping of fields."""


@dataclass(frozen=True)
class Registry(Generic[ConfigT, FactoryT]):
    """The components of one kind.

    Attributes:
        kind: their config folder under `configs/` ("planners", "controllers").
        field: the config field naming the component ("planner", "controller"), also the word for one in messages.
        default: the name of the default component.
        entries: name -> (config model, factory).
    """

    kind: str
    field: str
    default: str
    entries: Mapping[str, tuple[type[ConfigT], FactoryT]]

    def __post_init__(self) -> None:
        if self.default not in self.entries:
            raise ValueError(f"the default {self.field} {self.default!r} is not registered")

    def available(self) -> list[str]:
        """The registered names, the default first."""
        return [self.default, *sorted(name for name in self.entries if name != self.default)]

    def factory(self, name: str) -> FactoryT:
        """The factory of component `name` (ValueError naming the available ones for an unknown name)."""
        return self._entry(name)[1]

    def load_config(self, name: str, config: ConfigSource = None) -> ConfigT:
        """The validated config of component `name` (see `ConfigSource`).

        Raises:
            ValueError: an unknown name.
            ConfigError: naming the file (or "<name> <field> config"), the field and the reason.
        """
        model = self._entry(name)[0]
        return load_component_config(model, config, kind=self.kind, name=name, field=self.field)

    def _entry(self, name: str) -> tuple[type[ConfigT], FactoryT]:
        if name not in self.entries:
            raise ValueError(f"unknown {self.field} {name!r}; available: {', '.join(self.available())}")
        return self.entries[name]
