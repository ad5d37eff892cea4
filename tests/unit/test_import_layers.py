"""Imports flow one way (STYLE §2): values -> pure cores -> adapters -> station -> app.

Parses every module of `gcs` (function-level and `TYPE_CHECKING` imports included) and fails on
an import from a higher layer, on a cycle between rooms, and on anything but the composition
importing the assembly. The few edge modules that read files of another room's format are
listed with the reason. docs/architecture.md opens with the same map.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

PACKAGE = Path(__file__).resolve().parents[2] / "gcs"

LAYERS: dict[str, int] = {
    # 0: shared value types, frames, configs and formats
    "types": 0,
    "geometry": 0,
    "frames": 0,
    "config_files": 0,
    "registry": 0,
    "vehicle": 0,
    "flightlog": 0,
    # 1: pure cores
    "sim_agents": 1,
    "control": 1,
    "virtual_world": 1,
    # 2: planning (on the world and the references)
    "planning": 2,
    # 3: headless runs on the simulated clock (the closed loop, planner scenarios)
    "headless": 3,
    # 4: gap analysis; 5: vehicle modelling workflows built on it
    "sim2real": 4,
    "identification": 5,
    # 6: agents (registry, state machine, backend interface, simulated backend)
    "agents": 6,
    # 7: adapters to the outside (MAVLink, mocap, files)
    "mavlink_link": 7,
    "mocap": 7,
    "recording": 7,
    # 8: the stand-in for hardware that cannot exist here, behind the MAVLink interface
    "px4_emulator": 8,
    # 9: agent backends built on adapters (physical agents; zenoh agents)
    "physical": 9,
    "bridge": 9,
    # 10: the station (clock, command path, safety); 11: what observes it
    "station": 10,
    "observers": 11,
    # 12: the operator interfaces (they see the running server through `gcs.api.context.Context`)
    "api": 12,
    "ui": 12,
    # 13: the composition; 14: entry points
    "app": 13,
    "commands": 14,
    "cli": 14,
    "__init__": 14,
}

EDGE_MODULES = {
    "gcs.sim2real.inputs": "the gap tool's file edge: reads ULogs and MCAP sessions through their converters",
    "gcs.identification.report_command": "the modelling report's file edge: reads MCAP sessions",
}

ASSEMBLY = "gcs.app.assembly"
"""The builder: only the composition (`gcs.app`) and the entry points may import it."""


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)


def _room_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("gcs."):
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module == "gcs":
            found.update(f"gcs.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("gcs."))
    return found


def _modules() -> dict[str, set[str]]:
    return {_module_name(path): _imports(path) for path in PACKAGE.rglob("*.py")}


def test_every_room_has_a_layer():
    rooms = {p.name for p in PACKAGE.iterdir() if p.is_dir() and any(p.glob("*.py"))}
    rooms |= {p.stem for p in PACKAGE.glob("*.py")}
    assert rooms - set(LAYERS) == set(), "give each new room a layer in LAYERS"


def test_every_room_is_a_package():
    rooms = [p for p in PACKAGE.iterdir() if p.is_dir() and any(p.glob("*.py"))]
    missing = [room.name for room in rooms if not (room / "__init__.py").exists()]
    assert missing == [], "each room has an __init__.py that says what it is for"


def test_imports_flow_one_way():
    violations = []
    for module, imported in _modules().items():
        if module in EDGE_MODULES:
            continue
        layer = LAYERS[_room_of(module)]
        for target_module in imported:
            target = LAYERS.get(_room_of(target_module))
            if target is not None and target > layer:
                violations.append(f"{module} (layer {layer}) imports {target_module} (layer {target})")
    assert violations == []


def test_rooms_have_no_cycles():
    edges: dict[str, set[str]] = {}
    for module, imported in _modules().items():
        if module in EDGE_MODULES:
            continue
        room = _room_of(module)
        edges.setdefault(room, set()).update(
            _room_of(target) for target in imported if _room_of(target) != room and _room_of(target) in LAYERS
        )
    cycles = [
        f"{room} <-> {other}" for room, targets in edges.items() for other in targets if room in edges.get(other, set())
    ]
    assert cycles == []


def test_only_the_composition_imports_the_assembly():
    importers = [
        module
        for module, imported in _modules().items()
        if any(target == ASSEMBLY or target.startswith(ASSEMBLY + ".") for target in imported)
        and _room_of(module) not in {"app", "commands"}
    ]
    assert importers == [], "api/, ui/ and the rooms below see a running server through gcs.api.context.Context"
