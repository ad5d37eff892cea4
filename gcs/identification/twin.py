"""The twin: a vehicle config plus the effects the gap tool selected (pure; JSON file reading at the edge).

The gap tool (`gcs gap diagnose --json`) writes `selected`: a list of
`{"effect": name, "params": {param: value}}` whose names are `EffectsConfig` field names. The
twin is the nominal config with exactly those effects (replacing any `effects` block it had,
since the gap was measured against the nominal model), so the simulator flies it like the
physical drone. A thrust_scale k is kept as an effect; `implied_motor_constant` reports the k_t
the real vehicle behaves as if it had (k x k_t), for the bench comparison.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gcs.config_files import ConfigError, validate_mapping
from gcs.vehicle import EffectsConfig, VehicleConfig

NULL_PARAMETER_VALUES = {"k": 1.0}
"""A parameter at this value (others: 0) means the effect is absent."""


def effects_from_selected(selected: Sequence[Mapping[str, Any]], source: str = "gap selection") -> EffectsConfig:
    """`EffectsConfig` from the gap tool's `selected` list; effects whose parameters are all null are dropped."""
    block: dict[str, dict[str, float]] = {}
    known = set(EffectsConfig.model_fields)
    for index, entry in enumerate(selected):
        if not isinstance(entry, Mapping) or "effect" not in entry or "params" not in entry:
            raise ConfigError(f"{source}: selected[{index}] must be an object with 'effect' and 'params'")
        name = str(entry["effect"])
        if name not in known:
            known_text = ", ".join(sorted(known))
            raise ConfigError(f"{source}: selected[{index}]: unknown effect {name!r}; known: {known_text}")
        params = {str(k): float(v) for k, v in dict(entry["params"]).items()}
        if all(v == NULL_PARAMETER_VALUES.get(k, 0.0) for k, v in params.items()):
            continue
        if name == "rotor_drag":
            params = {k: max(v, 0.0) for k, v in params.items()}  # a drag fitted slightly negative is none
        block[name] = params
    effects = validate_mapping(EffectsConfig, block, source)
    if not isinstance(effects, EffectsConfig):  # pragma: no cover - validate_mapping returns its model
        raise ConfigError(f"{source}: not an effects block")
    return effects


def make_twin(vehicle: VehicleConfig, effects: EffectsConfig, *, name: str | None = None) -> VehicleConfig:
    """`vehicle` with `effects` as its effects block, named `<name>_twin` unless `name` is given."""
    data = vehicle.model_dump(mode="json")
    data["effects"] = effects.model_dump(mode="json", exclude_none=True)
    data["name"] = name or f"{vehicle.name}_twin"
    active = ", ".join(effects.active()) or "none"
    data["description"] = f"twin of {vehicle.name}: nominal model + effects found by the gap tool ({active})"
    data["assumed"] = [a for a in data["assumed"] if not a.startswith("effects")]  # fitted, not assumed
    return validate_mapping(VehicleConfig, data, f"twin of {vehicle.name}")


def implied_motor_constant(vehicle: VehicleConfig) -> float:
    """k_t x thrust_scale.k [N s^2/rad^2]: the thrust constant the twin flies with."""
    scale = vehicle.effects.thrust_scale
    return vehicle.rotor.motor_constant * (scale.k if scale is not None else 1.0)


def read_gap_selection(path: str | Path) -> list[dict[str, Any]]:
    """The `selected` list of a `gcs gap diagnose --json` file."""
    path = Path(path)
    try:
        document = json.loads(path.read_text())
    except OSError as error:
        raise ConfigError(f"{path}: cannot read: {error.strerror}") from None
    except json.JSONDecodeError as error:
        raise ConfigError(f"{path}: not valid JSON: {error}") from None
    if not isinstance(document, dict) or not isinstance(document.get("selected"), list):
        raise ConfigError(f"{path}: expected the JSON of `gcs gap diagnose --json` with a 'selected' list")
    return list(document["selected"])


def twin_from_gap_file(vehicle: VehicleConfig, gap_json: str | Path, *, name: str | None = None) -> VehicleConfig:
    """The twin of `vehicle` from a gap-tool JSON file."""
    return make_twin(vehicle, effects_from_selected(read_gap_selection(gap_json), str(gap_json)), name=name)
