"""Locating and reading YAML config files with errors a user can act on."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

_PACKAGE_DIR = Path(__file__).resolve().parent
# Source checkout: <repo>/configs; installed wheel: gcs/_configs (see pyproject force-include).
CONFIG_ROOTS = (_PACKAGE_DIR.parent / "configs", _PACKAGE_DIR / "_configs")

ModelT = TypeVar("ModelT", bound=BaseModel)


class ConfigError(ValueError):
    """A config file that cannot be used; the message names the file, the field and the reason."""


def config_dir(kind: str) -> Path:
    """The folder holding configs of one kind ("vehicles", "controllers", ...)."""
    for root in CONFIG_ROOTS:
        if (root / kind).is_dir():
            return root / kind
    raise ConfigError(f"no config folder {kind!r} under {', '.join(str(r) for r in CONFIG_ROOTS)}")


def resolve_config(kind: str, name_or_path: str | Path) -> Path:
    """A path to a config file: an existing path as given, else `configs/<kind>/<name>.yaml`."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(f"{path}: no such config file")
        return path
    candidate = config_dir(kind) / f"{name_or_path}.yaml"
    if not candidate.is_file():
        known = sorted(p.stem for p in config_dir(kind).glob("*.yaml"))
        raise ConfigError(f"unknown {kind} config {str(name_or_path)!r}; known: {', '.join(known)}")
    return candidate


def available_configs(kind: str) -> list[str]:
    return sorted(p.stem for p in config_dir(kind).glob("*.yaml"))


def validate_mapping(model: type[ModelT], data: Any, source: str) -> ModelT:
    """Validate `data` against `model`, turning pydantic's errors into one ConfigError."""
    try:
        return model.model_validate(data)
    except ValidationError as error:
        lines = []
        for item in error.errors():
            location = ".".join(str(part) for part in item["loc"]) or "(top level)"
            reason = item["msg"].removeprefix("Value error, ")
            lines.append(f"{source}: field {location!r}: {reason}")
        raise ConfigError("\n".join(lines)) from None


def load_yaml_model(model: type[ModelT], path: str | Path) -> ModelT:
    """Read a YAML file and validate it against `model`."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {error}") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read: {error.strerror}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return validate_mapping(model, data, str(path))


def load_component_config(
    model: type[ModelT], config: str | Path | Mapping[str, Any] | None, *, kind: str, name: str, field: str
) -> ModelT:
    """The validated config of the component `name` (a planner, a controller, ...).

    Args:
        model: the pydantic model of the component's config; `field` names the component in it.
        config: None for the shipped `configs/<kind>/<name>.yaml`; a preset name or a file path;
            or a mapping of fields (validated the same way; missing fields take the model's defaults).
        kind: the config folder ("planners", "controllers").
        name: the registered component, written into a mapping and checked against a file.
        field: the model's field naming the component ("planner", "controller").

    Raises:
        ConfigError: naming the file (or "<name> <field> config"), the field and the reason.
    """
    if config is None:
        config = name
    if isinstance(config, Mapping):
        return validate_mapping(model, {field: name, **config}, f"{name} {field} config")
    path = resolve_config(kind, config)
    loaded = load_yaml_model(model, path)
    configures = getattr(loaded, field)
    if configures != name:
        raise ConfigError(f"{path}: field {field!r}: configures {configures!r}, not {name!r}")
    return loaded
