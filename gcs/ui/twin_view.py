"""The shadow twins in the UI: ghosts in the scene and the live gap |p_real - p_twin| as a table and a plot.

Each twin set (nominal, fitted) is one batched mesh of translucent copies of the physical
agents' mesh, so the operator sees the physical drone, its nominal model and its fitted twin
side by side on the same setpoints. The panel lists the gap per agent and plots the largest
gap of each set over the last `PLOT_WINDOW_S`.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import viser

from gcs.agents.registry import AgentRegistry
from gcs.observers.twins import FITTED, NOMINAL, TwinSnapshot
from gcs.ui import meshes

GHOST_RGB = {NOMINAL: (160, 160, 160), FITTED: (60, 200, 110)}
GHOST_OPACITY = 0.45
GHOST_SCALE_M = 0.3
"""Drawn size of a twin [m] (the agents' drawn size)."""
PLOT_POINTS = 200
GAP_ROWS = 12
"""Agents listed in the gap table."""


class TwinGhosts:
    """One translucent batched mesh per twin set; re-created when a set's rows change (a fitted twin loaded)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self._handles: dict[str, tuple[tuple[int, ...], viser.BatchedMeshHandle]] = {}

    def update(self, snapshots: list[TwinSnapshot]) -> None:
        names = {snap.name for snap in snapshots}
        for name in [n for n in self._handles if n not in names]:
            self._handles.pop(name)[1].remove()
        for snap in snapshots:
            rows = tuple(int(r) for r in snap.rows)
            known = self._handles.get(snap.name)
            if known is None or known[0] != rows:
                if known is not None:
                    known[1].remove()
                vertices, faces = meshes.quad_frame()
                handle = self.scene.add_batched_meshes_simple(
                    f"/twins/{snap.name}", vertices, faces, snap.quaternion, snap.position_m,
                    batched_scales=np.full(len(rows), GHOST_SCALE_M),
                    batched_colors=GHOST_RGB.get(snap.name, (200, 200, 200)), opacity=GHOST_OPACITY, lod="off",
                )
                self._handles[snap.name] = (rows, handle)
                continue
            handle = known[1]
            handle.batched_positions = snap.position_m
            handle.batched_wxyzs = snap.quaternion


class TwinPanel:
    """A GUI folder with the gap table and a uPlot of the largest gap per twin set."""

    def __init__(self, gui: viser.GuiApi, registry: AgentRegistry, resync_interval_s: float | None) -> None:
        self.registry = registry
        every = f"every {resync_interval_s:g} s in flight and" if resync_interval_s else ""
        with gui.add_folder("Shadow twins"):
            gui.add_markdown(
                "Ghosts: grey = nominal model, green = fitted twin, flown on the physical agents' setpoints; "
                f"re-synchronised {every} on the ground."
            )
            self.table = gui.add_markdown("")
            self._times: deque[float] = deque(maxlen=PLOT_POINTS)
            self._gaps: dict[str, deque[float]] = {name: deque(maxlen=PLOT_POINTS) for name in (NOMINAL, FITTED)}
            empty = np.zeros(1)
            self.plot = gui.add_uplot(
                (empty, empty, empty),
                (
                    {"label": "t [s]"},
                    {"label": "nominal max |p_real - p_twin| [m]", "stroke": "#888888", "width": 2},
                    {"label": "fitted max |p_real - p_twin| [m]", "stroke": "#3cc86e", "width": 2},
                ),
                title="twin gap",
                scales={"x": {"time": False}},
                aspect=1.6,
            )
        self._table_text = ""

    def update(self, time_s: float, snapshots: list[TwinSnapshot]) -> None:
        """Refresh the table and the plot (call at a few Hz)."""
        by_name = {snap.name: snap for snap in snapshots}
        self._times.append(time_s)
        for name, values in self._gaps.items():
            snap = by_name.get(name)
            values.append(float(snap.gap_m.max()) if snap is not None and snap.gap_m.size else float("nan"))
        self.plot.data = (np.array(self._times), np.array(self._gaps[NOMINAL]), np.array(self._gaps[FITTED]))
        lines = ["| id | nominal gap [m] | fitted gap [m] |", "|---|---|---|"]
        nominal, fitted = by_name.get(NOMINAL), by_name.get(FITTED)
        rows = nominal.rows if nominal is not None else (fitted.rows if fitted is not None else np.zeros(0, int))
        for row in rows[:GAP_ROWS]:
            cells = [_gap_cell(snap, int(row)) for snap in (nominal, fitted)]
            lines.append(f"| {self.registry.ids[int(row)]} | {cells[0]} | {cells[1]} |")
        table = "\n".join(lines) if rows.size else "no physical agents"
        if table != self._table_text:
            self.table.content = self._table_text = table


def _gap_cell(snap: TwinSnapshot | None, row: int) -> str:
    if snap is None:
        return "-"
    found = np.flatnonzero(snap.rows == row)
    if not found.size:
        return "-"
    k = int(found[0])
    return f"{snap.gap_m[k]:.2f} (peak {snap.peak_gap_m[k]:.2f})" if snap.flying[k] else "on ground"
