"""Where the residual concentrates: ranked statements with numbers (issue #7 "where").

Residuals r (filtered acceleration, measured minus model) at the evaluation points are
grouped by axis (world and body), speed, height above ground, measured acceleration,
proximity to agents above, flight phase and time. Each factor gets a score, the spread of the
per-bin RMS relative to the overall RMS (axes: the excess over an isotropic 1/3 share), and a
sentence; the list is sorted by score, largest first.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.sim2real.data import FlightData

_MIN_BIN_SHARE = 0.03
"""Bins holding fewer than this fraction of the points are not reported."""


@dataclass(frozen=True)
class Features:
    """Per-point features of all flights, concatenated. Shapes (M,) unless noted."""

    speed: np.ndarray
    height: np.ndarray
    acceleration: np.ndarray
    proximity: np.ndarray
    climb: np.ndarray
    time_fraction: np.ndarray
    rotation: np.ndarray  # (M, 3, 3)


def features(flights: Sequence[FlightData]) -> Features:
    parts: dict[str, list[np.ndarray]] = {k: [] for k in Features.__dataclass_fields__}
    for f in flights:
        i = f.index
        parts["speed"].append(np.linalg.norm(f.velocity[i], axis=1))
        parts["height"].append(f.height[i])
        parts["acceleration"].append(np.linalg.norm(f.measured, axis=1))
        if f.neighbours.shape[0]:
            offset = f.neighbours[:, i] - f.position[None, i]
            lateral = np.hypot(offset[..., 0], offset[..., 1])
            parts["proximity"].append(np.min(np.where(offset[..., 2] > 0, lateral, np.inf), axis=0))
        else:
            parts["proximity"].append(np.full(i.shape[0], np.inf))
        parts["climb"].append(f.velocity[i, 2])
        parts["time_fraction"].append(f.t[i] / f.t[-1])
        parts["rotation"].append(f.rotation[i])
    return Features(**{k: np.concatenate(v) for k, v in parts.items()})


def _binned(
    name: str, unit: str, values: np.ndarray, edges: Sequence[float], before: np.ndarray, after: np.ndarray
) -> dict[str, Any] | None:
    energy_before, energy_after = np.sum(before**2, axis=1), np.sum(after**2, axis=1)
    overall = float(np.sqrt(np.mean(energy_before)))
    bins: list[dict[str, Any]] = []
    for low, high in itertools.pairwise(edges):
        inside = (values >= low) & (values < high)
        share = float(np.mean(inside))
        if share < _MIN_BIN_SHARE:
            continue
        bins.append({
            "range": [float(low), float(high) if np.isfinite(high) else None],
            "share_of_points": share,
            "rms_before": float(np.sqrt(np.mean(energy_before[inside]))),
            "rms_after": float(np.sqrt(np.mean(energy_after[inside]))),
        })
    if len(bins) < 2 or overall <= 0:
        return None
    rms = [b["rms_before"] for b in bins]
    low_bin, high_bin = bins[int(np.argmin(rms))], bins[int(np.argmax(rms))]

    def label(b: dict[str, Any]) -> str:
        lo, hi = b["range"]
        return f"{name} {lo:g}-{hi:g} {unit}" if hi is not None else f"{name} above {lo:g} {unit}"

    statement = (
        f"residual RMS is {high_bin['rms_before']:.3f} m/s^2 at {label(high_bin)} "
        f"({100 * high_bin['share_of_points']:.0f}% of points) vs {low_bin['rms_before']:.3f} at {label(low_bin)}; "
        f"after the selected effects {high_bin['rms_after']:.3f} vs {low_bin['rms_after']:.3f}"
    )
    score = (max(rms) - min(rms)) / overall
    return {"factor": name, "score": float(score), "statement": statement, "bins": bins}


def localize(
    flights: Sequence[FlightData], before: Sequence[np.ndarray], after: Sequence[np.ndarray]
) -> list[dict[str, Any]]:
    """Ranked localisation statements (dicts: factor, score, statement, details) for residuals (M, 3) per flight."""
    feats = features(flights)
    r0, r1 = np.concatenate(before), np.concatenate(after)
    out: list[dict[str, Any]] = []
    total0, total1 = float(np.sum(r0**2)), float(np.sum(r1**2))
    if total0 <= 0:
        return out
    world = np.sum(r0**2, axis=0) / total0
    body = np.sum(np.einsum("mji,mj->mi", feats.rotation, r0) ** 2, axis=0) / total0
    horizontal = float(world[0] + world[1])
    after_share = float(np.sum(r1[:, :2] ** 2) / total1) if total1 > 0 else 0.0
    out.append({
        "factor": "axis_world",
        "score": float(max(horizontal - 2 / 3, world[2] - 1 / 3) * 3),
        "statement": f"{100 * horizontal:.0f}% of the residual energy is horizontal and {100 * world[2]:.0f}% vertical "
        f"(x {100 * world[0]:.0f}%, y {100 * world[1]:.0f}%); after the selected effects "
        f"{100 * after_share:.0f}% horizontal, total energy {100 * total1 / total0:.0f}% of before",
        "shares": {"x": float(world[0]), "y": float(world[1]), "z": float(world[2])},
    })
    out.append({
        "factor": "axis_body",
        "score": float((np.max(body) - 1 / 3) * 1.5),
        "statement": f"{100 * body[2]:.0f}% of the residual energy is along the thrust axis (body z), "
        f"{100 * body[0]:.0f}% body x, {100 * body[1]:.0f}% body y",
        "shares": {"x": float(body[0]), "y": float(body[1]), "z": float(body[2])},
    })
    inf = float("inf")
    factors = [
        ("speed", "m/s", feats.speed, [0, 0.3, 1.0, 2.0, 3.0, inf]),
        ("height", "m", feats.height, [-inf, 0.2, 0.4, 0.8, 1.5, inf]),
        ("acceleration", "m/s^2", feats.acceleration, [0, 0.5, 1.5, 3.0, 6.0, inf]),
        ("lateral distance to an agent above", "m", feats.proximity, [0, 0.3, 0.6, 1.2, inf]),
        ("vertical speed", "m/s", feats.climb, [-inf, -0.3, 0.3, inf]),
        ("time fraction of the flight", "", feats.time_fraction, [0, 0.25, 0.5, 0.75, 1.01]),
    ]
    for name, unit, values, edges in factors:
        entry = _binned(name, unit, values, edges, r0, r1)
        if entry is not None:
            out.append(entry)
    return sorted(out, key=lambda e: -e["score"])
