"""Imports flow one way (STYLE §2): shared types -> pure cores -> agents -> adapters -> api/ui -> server.

Parses every module of `gcs` (function-level imports included) and fails on an import from a
higher layer. The few edge modules that read files of another package's format are listed
with the reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

PACKAGE = Path(__file__).resolve().parents[2] / "gcs"

LAYERS: dict[str, int] = {
    # 0: shared value types, configs and formats
    "types": 0,
    "geometry": 0,
    "config_files": 0,
    "vehicle": 0,
    "flightlog": 0,
    # 1: pure cores
    "sim_agents": 1,
    "control": 1,
    "virtual_world": 1,
    # 2: cores built on cores (planning, gap analysis, the headless closed loop)
    "planning": 2,
    "sim2real": 2,
    "headless": 2,
    # 3: workflows combining cores
    "identification": 3,
    # 4: agents (registry, state machine, backend interface)
    "agents": 4,
    # 5: adapters to the outside (MAVLink, mocap, files, zenoh)
    "mavlink_link": 5,
    "mocap": 5,
    "recording": 5,
    "bridge": 5,
    # 6: the running station, its REST API and UI
    "runtime": 6,
    "api": 6,
    "ui": 6,
    # 7: assembly and entry points
    "server": 7,
    "commands": 7,
    "cli": 7,
    "__init__": 7,
}

SHARED_MODULES = {
    "gcs.mavlink_link.frames": "the one ENU/NED conversion (pure, only imports gcs.geometry), for the ULog import",
}
EDGE_MODULES = {
    "gcs.sim2real.inputs": "the gap tool's file edge: reads ULogs and MCAP sessions through their converters",
    "gcs.identification.report_command": "the modelling report's file edge: reads MCAP sessions",
}


def _package_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("gcs."):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("gcs."))
    return found


def test_every_package_has_a_layer():
    packages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    packages |= {p.stem for p in PACKAGE.glob("*.py")}
    assert packages - set(LAYERS) == set(), "give each new package a layer in LAYERS"


def test_imports_flow_one_way():
    violations = []
    for path in PACKAGE.rglob("*.py"):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if module in EDGE_MODULES:
            continue
        layer = LAYERS[_package_of(module)]
        for imported in _imports(path):
            if imported in SHARED_MODULES:
                continue
            target = LAYERS.get(_package_of(imported))
            if target is not None and target > layer:
                violations.append(f"{module} (layer {layer}) imports {imported} (layer {target})")
    assert violations == []
