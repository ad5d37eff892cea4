"""The 3D scene: ground, obstacles, geofence, agents by kind, labels, plans, goals, safety radii.

Agents are batched meshes (one per kind) plus batched axes, so 100 or 1,000 agents cost
one message per update (DESIGN §9). Physical agents are orange X frames, virtual ones
cyan diamonds; a safety sphere per agent turns red while it collides. Labels and plans
change rarely and are only re-sent when they do.
"""

from __future__ import annotations

import numpy as np
import viser

from gcs.agents.registry import AgentRegistry
from gcs.station.snapshot import StationSnapshot
from gcs.ui import meshes
from gcs.virtual_world.world import World

PHYSICAL_RGB = (255, 120, 30)
VIRTUAL_RGB = (40, 190, 255)
OBSTACLE_RGB = (120, 130, 110)
SAFE_RGB = (150, 150, 150)
COLLIDING_RGB = (255, 30, 30)
GOAL_RGB = (60, 220, 90)
PLAN_RGB = (255, 220, 0)
AGENT_SCALE_M = 0.3
"""Drawn size of an agent [m] (larger than a 12 cm drone so it is visible from afar)."""
LABEL_MOVE_THRESHOLD_M = 0.05
"""A label is re-sent only after its agent moved this far [m]."""
_HIDDEN = 1e-4


class SceneView:
    """Owns the scene nodes; `update(snapshot)` pushes the latest state (call at the UI rate)."""

    def __init__(self, scene: viser.SceneApi, world: World, registry: AgentRegistry) -> None:
        self.scene = scene
        self.registry = registry
        self._add_world(world)
        n = registry.count
        self._physical = np.flatnonzero(registry.physical)
        self._virtual = np.flatnonzero(~registry.physical)
        identity = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        zeros = np.zeros((n, 3))
        self._agents: dict[str, tuple[np.ndarray, viser.BatchedMeshHandle]] = {}
        for kind, rows, mesh, rgb in (
            ("physical", self._physical, meshes.quad_frame(), PHYSICAL_RGB),
            ("virtual", self._virtual, meshes.octahedron(), VIRTUAL_RGB),
        ):
            if rows.size:
                handle = scene.add_batched_meshes_simple(
                    f"/agents/{kind}", mesh[0], mesh[1], identity[rows], zeros[rows],
                    batched_scales=np.full(rows.size, AGENT_SCALE_M), batched_colors=rgb, lod="off",
                )
                self._agents[kind] = (rows, handle)
        self._axes = scene.add_batched_axes("/agents/axes", identity, zeros, axes_length=0.25, axes_radius=0.012)
        sphere = meshes.icosphere()
        self._safety = scene.add_batched_meshes_simple(
            "/agents/safety", sphere[0], sphere[1], identity, zeros, batched_scales=registry.radius_m,
            batched_colors=np.tile(SAFE_RGB, (n, 1)), wireframe=True, opacity=0.5, lod="off",
        )
        goal = meshes.octahedron()
        self._goals = scene.add_batched_meshes_simple(
            "/goals", goal[0], goal[1], identity, zeros, batched_scales=np.full(n, _HIDDEN),
            batched_colors=GOAL_RGB, opacity=0.8, lod="off",
        )
        self._labels = [
            scene.add_label(f"/labels/{a.agent_id}", f"{a.agent_id} {a.kind[0].upper()}", position=(0.0, 0.0, 0.0))
            for a in registry.agents
        ]
        self._label_positions = np.full((n, 3), np.inf)
        self._label_texts = [""] * n
        self._plans: viser.LineSegmentsHandle | None = None
        self._colliding = np.zeros(n, dtype=bool)

    def _add_world(self, world: World) -> None:
        low, high = world.bounds.min_m, world.bounds.max_m
        size = high - low
        center = 0.5 * (low + high)
        self.scene.add_grid(
            "/ground", width=float(size[0]), height=float(size[1]), plane="xy", cell_size=1.0, section_size=5.0,
            position=(float(center[0]), float(center[1]), float(low[2])),
        )
        cylinders = world.cylinders
        if cylinders.count:
            v, f = meshes.cylinder()
            height = cylinders.z_max_m - cylinders.z_min_m
            self.scene.add_batched_meshes_simple(
                "/world/pillars", v, f, np.tile([1.0, 0.0, 0.0, 0.0], (cylinders.count, 1)),
                np.column_stack([cylinders.center_xy_m, cylinders.z_min_m]),
                batched_scales=np.column_stack([cylinders.radius_m, cylinders.radius_m, height]),
                batched_colors=OBSTACLE_RGB, lod="off",
            )
        boxes = world.boxes
        if boxes.count:
            v, f = meshes.box()
            yaw = boxes.yaw_rad
            wxyz = np.column_stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)])
            self.scene.add_batched_meshes_simple(
                "/world/boxes", v, f, wxyz, boxes.center_m, batched_scales=2.0 * boxes.half_size_m,
                batched_colors=OBSTACLE_RGB, lod="off",
            )
        spheres = world.spheres
        if spheres.count:
            v, f = meshes.icosphere()
            self.scene.add_batched_meshes_simple(
                "/world/spheres", v, f, np.tile([1.0, 0.0, 0.0, 0.0], (spheres.count, 1)), spheres.center_m,
                batched_scales=spheres.radius_m, batched_colors=OBSTACLE_RGB, lod="off",
            )
        fence = world.geofence
        corners = fence.vertices_xy_m
        nxt = np.roll(corners, -1, axis=0)
        segments = []
        for z in (fence.z_min_m, fence.z_max_m):
            segments += [[[*a, z], [*b, z]] for a, b in zip(corners, nxt, strict=True)]
        segments += [[[*a, fence.z_min_m], [*a, fence.z_max_m]] for a in corners]
        self.scene.add_line_segments("/world/geofence", np.array(segments), (255, 60, 60), thickness=0.03)
        for name, region, rgb in (("start", world.start_region, (80, 80, 255)), ("goal", world.goal_region, GOAL_RGB)):
            if region is not None:
                (x0, y0, _), (x1, y1, _) = region.min_m, region.max_m
                square = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
                z = float(low[2]) + 0.01
                lines = [[[*a, z], [*b, z]] for a, b in zip(square, np.roll(square, -1, axis=0), strict=True)]
                self.scene.add_line_segments(f"/world/{name}_region", np.array(lines), rgb, thickness=0.05)

    def update(self, snap: StationSnapshot, labels: bool = True) -> None:
        """Push the live station's snapshot (see `draw`)."""
        self.draw(
            snap.position_m, snap.quaternion, snap.colliding, snap.goal_m,
            [snap.state_label(i) for i in range(snap.states.shape[0])] if labels else None,
        )

    def draw(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        colliding: np.ndarray,
        goal_m: np.ndarray,
        state_labels: list[str] | None = None,
    ) -> None:
        """Draw these arrays (live view and replay): positions, attitudes, goals, safety colours, labels.

        Args:
            position: (N, 3) [m; ENU]; quaternion: (N, 4) wxyz body->world.
            colliding: (N,) bool; goal_m: (N, 3) [m], NaN rows without a goal.
            state_labels: flight state per agent for the labels; None leaves the labels as they are.
                Labels are one message each (they cannot be batched), so the live view refreshes
                them at a lower rate than the batched meshes.
        """
        for rows, handle in self._agents.values():
            handle.batched_positions = position[rows]
            handle.batched_wxyzs = quaternion[rows]
        self._axes.batched_positions = position
        self._axes.batched_wxyzs = quaternion
        self._safety.batched_positions = position
        if not np.array_equal(colliding, self._colliding):
            self._colliding = colliding.copy()
            self._safety.batched_colors = np.where(self._colliding[:, None], COLLIDING_RGB, SAFE_RGB).astype(np.uint8)
        has_goal = ~np.isnan(goal_m[:, 0])
        self._goals.batched_positions = np.where(has_goal[:, None], goal_m, position)
        self._goals.batched_scales = np.where(has_goal, 0.12, _HIDDEN)
        if state_labels is None:
            return
        moved = np.linalg.norm(position - self._label_positions, axis=1) > LABEL_MOVE_THRESHOLD_M
        for index, state in enumerate(state_labels):
            agent = self.registry.agents[index]
            text = f"{agent.agent_id} {agent.kind[0].upper()} {state}"
            if text != self._label_texts[index]:
                self._labels[index].text = text
                self._label_texts[index] = text
            if moved[index]:
                self._labels[index].position = tuple(position[index] + (0.0, 0.0, 0.25))
                self._label_positions[index] = position[index]

    def update_plans(self, paths: list[np.ndarray]) -> None:
        """Draw each agent's planned path (P, 3) as line segments (call at the planning rate or slower)."""
        segments = [np.stack([p[:-1], p[1:]], axis=1) for p in paths if p.shape[0] >= 2]
        if not segments:
            if self._plans is not None:
                self._plans.visible = False
            return
        # Re-adding under the same name replaces the node (point count and colours change together).
        self._plans = self.scene.add_line_segments("/plans", np.concatenate(segments), PLAN_RGB, thickness=0.03)
