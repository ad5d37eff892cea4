"""Unit meshes for batched scene objects: vertices (V, 3) float32 and faces (F, 3) uint32."""

from __future__ import annotations

import numpy as np


def cylinder(segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Radius 1, height 1, axis z, base at z = 0 (scale by (r, r, h) per instance)."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    bottom = np.column_stack([ring, np.zeros(segments)])
    top = np.column_stack([ring, np.ones(segments)])
    vertices = np.concatenate([bottom, top, [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    sides = np.concatenate([np.stack([i, j, i + segments], 1), np.stack([j, j + segments, i + segments], 1)])
    caps = np.concatenate([
        np.stack([np.full(segments, 2 * segments), j, i], 1),
        np.stack([np.full(segments, 2 * segments + 1), i + segments, j + segments], 1),
    ])
    return vertices.astype(np.float32), np.concatenate([sides, caps]).astype(np.uint32)


def box() -> tuple[np.ndarray, np.ndarray]:
    """Cube of edge 1 centred at the origin."""
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    faces = np.array([
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
        [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],
    ])
    return corners.astype(np.float32), faces.astype(np.uint32)


def octahedron() -> tuple[np.ndarray, np.ndarray]:
    """Radius 1 diamond: the virtual agents' shape."""
    vertices = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return vertices.astype(np.float32), faces.astype(np.uint32)


def quad_frame(arm_m: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A flat X of two bars plus a hub: the physical agents' shape (unit arm length)."""
    parts = []
    for angle in (np.pi / 4, -np.pi / 4):
        v, f = box()
        v = v * np.array([2.0 * arm_m, 0.18, 0.12])
        c, s = np.cos(angle), np.sin(angle)
        v = v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        parts.append((v, f))
    v, f = box()
    parts.append((v * np.array([0.5, 0.5, 0.3]), f))
    vertices, faces, offset = [], [], 0
    for v, f in parts:
        vertices.append(v)
        faces.append(f + offset)
        offset += v.shape[0]
    return np.concatenate(vertices).astype(np.float32), np.concatenate(faces).astype(np.uint32)


def icosphere() -> tuple[np.ndarray, np.ndarray]:
    """Radius 1 icosahedron (safety spheres, drawn as wireframe)."""
    t = (1.0 + 5.0**0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return v.astype(np.float32), f.astype(np.uint32)
