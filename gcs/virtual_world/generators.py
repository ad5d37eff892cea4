"""Procedural obstacle layouts: the seeded random pillar forest.

Pure functions of their arguments and an injected `numpy.random.Generator`: the same seed
and parameters give the same forest on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.virtual_world.primitives import Cylinders

_CANDIDATE_BATCH = 256
"""Candidates drawn from the generator per round of dart throwing [-]."""


def _outside_keep_outs(
    centers: np.ndarray, radii: np.ndarray, circles: np.ndarray, rectangles: np.ndarray
) -> np.ndarray:
    """Candidates (B, 2), (B,) whose disc overlaps no keep-out circle (C, 3) or rectangle (R, 4) -> bool (B,)."""
    ok = np.ones(centers.shape[0], dtype=bool)
    if circles.size:
        gap = np.linalg.norm(centers[:, None, :] - circles[:, :2], axis=-1) - circles[:, 2] - radii[:, None]
        ok &= np.all(gap >= 0.0, axis=1)
    if rectangles.size:
        nearest = np.clip(centers[:, None, :], rectangles[:, :2], rectangles[:, 2:])
        ok &= np.all(np.linalg.norm(centers[:, None, :] - nearest, axis=-1) >= radii[:, None], axis=1)
    return ok


def generate_forest(
    rng: np.random.Generator,
    *,
    area_min_xy_m: tuple[float, float],
    area_max_xy_m: tuple[float, float],
    count: int,
    radius_range_m: tuple[float, float],
    height_range_m: tuple[float, float],
    min_gap_m: float,
    z_min_m: float = 0.0,
    keep_out_circles: np.ndarray | None = None,
    keep_out_rectangles: np.ndarray | None = None,
    max_attempts: int = 20_000,
) -> Cylinders:
    """Place `count` vertical pillars at random by dart throwing (rejection sampling).

    Every pillar lies wholly inside the area, overlaps no keep-out zone, and leaves at least
    `min_gap_m` of free space between its surface and every other pillar's surface.

    Args:
        rng: the random generator (seeded by the caller).
        area_min_xy_m: lower-left corner of the area [m; ENU].
        area_max_xy_m: upper-right corner of the area [m; ENU].
        count: number of pillars.
        radius_range_m: (low, high) pillar radius [m], drawn uniformly.
        height_range_m: (low, high) pillar height above z_min_m [m], drawn uniformly.
        min_gap_m: smallest surface-to-surface distance between two pillars [m].
        z_min_m: height of the pillar bottoms [m].
        keep_out_circles: zones with no pillar, rows (x, y, radius) [m], shape (C, 3).
        keep_out_rectangles: zones with no pillar, rows (x_min, y_min, x_max, y_max) [m], shape (R, 4).
        max_attempts: candidates to try before giving up.

    Returns:
        The pillars, in the order they were placed.

    Raises:
        ValueError: bad parameters, or fewer than `count` pillars fit in `max_attempts` tries.
    """
    low_xy, high_xy = np.asarray(area_min_xy_m, dtype=float), np.asarray(area_max_xy_m, dtype=float)
    forest = _Forest(low_xy, high_xy, count, radius_range_m, height_range_m, min_gap_m)
    forest.check()
    circles = np.zeros((0, 3)) if keep_out_circles is None else np.asarray(keep_out_circles, dtype=float).reshape(-1, 3)
    rects = np.zeros((0, 4)) if keep_out_rectangles is None else np.asarray(keep_out_rectangles, dtype=float)
    rects = rects.reshape(-1, 4)
    centers, radii, heights = _throw_darts(rng, forest, circles, rects, max_attempts)
    return Cylinders(centers, radii, np.full(count, z_min_m), z_min_m + heights)


@dataclass(frozen=True)
class _Forest:
    """What `generate_forest` places: `count` pillars in the area [m], radius and height ranges [m], the gap [m]."""

    low_xy: np.ndarray
    high_xy: np.ndarray
    count: int
    radius_range_m: tuple[float, float]
    height_range_m: tuple[float, float]
    min_gap_m: float

    def check(self) -> None:
        (r_low, r_high), (h_low, h_high) = self.radius_range_m, self.height_range_m
        if self.count < 0:
            raise ValueError(f"count must be >= 0, got {self.count}")
        if not 0.0 < r_low <= r_high or not 0.0 < h_low <= h_high:
            raise ValueError("radius and height ranges must be positive (low, high) pairs with low <= high")
        if self.min_gap_m < 0.0:
            raise ValueError(f"min_gap_m must be >= 0, got {self.min_gap_m}")
        if np.any(self.high_xy - self.low_xy <= 2.0 * r_high):
            area = f"{self.low_xy.tolist()}..{self.high_xy.tolist()}"
            raise ValueError(f"area {area} is too small for pillars of radius {r_high} m")


def _throw_darts(
    rng: np.random.Generator, forest: _Forest, circles: np.ndarray, rects: np.ndarray, max_attempts: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (count, 2), radii and heights (count,) of pillars placed one by one from batches of candidates."""
    count, min_gap_m = forest.count, forest.min_gap_m
    centers = np.zeros((count, 2))
    radii = np.zeros(count)
    heights = np.zeros(count)
    placed = 0
    attempts = 0
    while placed < count and attempts < max_attempts:
        batch = min(_CANDIDATE_BATCH, max_attempts - attempts)
        attempts += batch
        cand_r = rng.uniform(*forest.radius_range_m, batch)
        cand_h = rng.uniform(*forest.height_range_m, batch)
        cand_c = rng.uniform(forest.low_xy + cand_r[:, None], forest.high_xy - cand_r[:, None])
        keep = np.flatnonzero(_outside_keep_outs(cand_c, cand_r, circles, rects))
        # Sequential over the survivors of one batch: each must respect the ones placed before it.
        for i in keep:
            gaps = np.linalg.norm(centers[:placed] - cand_c[i], axis=1) - radii[:placed] - cand_r[i]
            if np.all(gaps >= min_gap_m):
                centers[placed], radii[placed], heights[placed] = cand_c[i], cand_r[i], cand_h[i]
                placed += 1
                if placed == count:
                    break
    if placed < count:
        raise ValueError(
            f"placed only {placed} of {count} pillars in {max_attempts} attempts; "
            "lower count or density, min_gap_m or the radius, or enlarge the area"
        )
    return centers, radii, heights
