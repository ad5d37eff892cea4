"""Which samples of a log are flight: ground contact and take-off/landing transients found from the data.

A log may hold the vehicle on the ground (before take-off, after touchdown, a hop), and real
autopilots do not say exactly when: PX4's land detector reports touchdown seconds late and its
EKF height sits tenths of a metre off on the ground, so neither the detector nor a height
threshold can be trusted alone. The rule here uses only what the motion and the thrust say:

In flight the thrust alone produces the specific force, |a + g e3| = k T/m with one calibration
k for the whole flight (up to the effects the tool looks for, a few percent to tens of percent).
On the ground, the ground carries the rest: the specific force stays near g while the thrust is
anywhere between zero and the weight. So with the *support ratio* s = (T/m) / |a + g e3|
(both through the same matched filter):

1. **the flight level** s_f is the median of s over the samples above half the ratio's 75th
   percentile (the upper cluster: the ground only ever lowers s), among the samples with s >= 1/3
   when they hold a run of at least a second (in flight s = 1/k and no thrust model is 3x off, so
   a long idle on the ground, s ~ 0.1, cannot be mistaken for the flight);
   its spread is the robust (MAD) relative spread of those samples;
2. **ground contact**: s < CONTACT_SUPPORT_FRACTION s_f, the thrust providing less than half of
   the specific force it provides in flight, while the vehicle is supported (|a + g e3| above
   g / 2; below that it is falling, which is flight);
3. **take-off and landing transients**: each contact span is extended, backwards and forwards,
   while s stays below the flight band s_f (1 - TRANSIENT_SPREADS x spread): the thrust ramping
   up on the ground before lift-off, or down after touchdown;
4. **motors off**: no thrust at all (a log without any thrust holds no flight);
5. **below the ground plane**: height under AIRBORNE_MIN_HEIGHT_M, where z = 0 is the floor (a
   mocap frame); not for logs whose sidecar says `"height_above_ground": false` (PX4's local
   frame has its origin where the EKF started, and its height is off on the ground).

Everything is unit-free in the thrust (s is relative to the flight's own level), so a thrust
scale, a heavy payload or a hover calibration do not move the boundary.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.types import GRAVITY_M_S2

THRUST_RATIO_CERTAIN_ERROR = 3.0
"""No thrust model is off by more than this factor (the same bound as the unit check of `gcs.sim2real.data`)."""
AIRBORNE_MIN_HEIGHT_M = 0.03
"""Samples below this height above the ground plane [m] are on the floor."""
CONTACT_SUPPORT_FRACTION = 0.5
"""Ground contact: the thrust provides less than this fraction of the specific force it provides in flight."""
MIN_SUPPORTED_SPECIFIC_FORCE_M_S2 = 0.5 * GRAVITY_M_S2
"""Below this specific force [m/s^2] the vehicle is falling (flight), not resting on anything."""
TRANSIENT_SPREADS = 4.0
"""A contact span extends while the support ratio stays this many in-flight spreads below the flight level."""
TRANSIENT_BAND_LIMITS = (0.5, 0.95)
"""The transient band (fraction of the flight level) is kept within these limits whatever the spread."""
_FLIGHT_QUANTILE = 75.0
MIN_FLIGHT_RUN_S = 1.0
"""The shortest run of plausible support that counts as a flight when the level is sought [s]."""
SPAN_MERGE_GAP_S = 0.5
"""Reported spans closer than this [s] are merged (the JSON lists where, not every sample)."""
MAX_REPORTED_SPANS = 20


@dataclass(frozen=True)
class Exclusion:
    """Samples of one log left out of the analysis by one rule.

    Attributes:
        rule: short name ("ground_contact", "takeoff_landing_transient", "below_ground_plane", "stale_rows").
        reason: the rule in words, with its numbers.
        samples: how many samples of the (uniform) log it removes.
        seconds: their duration [s].
        spans_s: (start, end) time spans [s from the log start], spans closer than SPAN_MERGE_GAP_S merged,
            at most MAX_REPORTED_SPANS.
    """

    rule: str
    reason: str
    samples: int
    seconds: float
    spans_s: tuple[tuple[float, float], ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"rule": self.rule, "reason": self.reason, "samples": self.samples, "seconds": self.seconds,
                "spans_s": [list(span) for span in self.spans_s]}


@dataclass(frozen=True)
class Segmentation:
    """The flight part of a log.

    Attributes:
        excluded: samples that are not flight (T,) bool.
        exclusions: one entry per rule that removed something.
        support_level: the flight level s_f of the support ratio (T/m over |a + g|) [-].
        support_spread: its robust relative spread in flight [-].
    """

    excluded: np.ndarray
    exclusions: tuple[Exclusion, ...]
    support_level: float
    support_spread: float


def spans(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index spans [start, end) of the True runs of a boolean mask (T,)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def exclusion(rule: str, reason: str, mask: np.ndarray, t: np.ndarray, dt: float) -> Exclusion:
    """An `Exclusion` for the samples of `mask` (T,) on the time grid `t` [s]; spans merged and capped for reading."""
    runs: list[tuple[float, float]] = []
    for a, b in spans(mask):
        start, end = float(t[a]), float(t[b - 1] + dt)
        if runs and start - runs[-1][1] < SPAN_MERGE_GAP_S:
            runs[-1] = (runs[-1][0], end)
        else:
            runs.append((start, end))
    return Exclusion(rule, reason, int(mask.sum()), float(mask.sum() * dt), tuple(runs[:MAX_REPORTED_SPANS]))


def flight_support_level(support: np.ndarray, dt: float) -> tuple[float, float]:
    """Flight level and robust relative spread of the support ratio (T,) in time order (NaN where undefined).

    In flight s = 1/k, and no thrust model is off by more than `THRUST_RATIO_CERTAIN_ERROR`, so the level
    is sought among the samples with s >= 1/3 when they hold a flight (a run of at least
    `MIN_FLIGHT_RUN_S`): a log that idles on the ground for most of its length (s ~ 0.1) still finds its
    flight level, and a log whose thrust never carries (scattered samples above 1/3) keeps its own.
    """
    positive = np.isfinite(support) & (support > 0)
    values = support[positive]
    if values.size == 0:
        return float("nan"), float("nan")
    plausible = positive & (np.nan_to_num(support) >= 1.0 / THRUST_RATIO_CERTAIN_ERROR)
    if max((b - a for a, b in spans(plausible)), default=0) * dt >= MIN_FLIGHT_RUN_S:
        values = support[plausible]
    upper = values[values >= 0.5 * np.percentile(values, _FLIGHT_QUANTILE)]
    level = float(np.median(upper))
    band = upper[(upper > CONTACT_SUPPORT_FRACTION * level) & (upper < level / CONTACT_SUPPORT_FRACTION)]
    spread = 1.4826 * float(np.median(np.abs(band - level))) / level if band.size else 0.0
    return level, spread


def select_airborne(
    t: np.ndarray, dt: float, thrust_acceleration: np.ndarray, specific_force: np.ndarray, height: np.ndarray | None
) -> Segmentation:
    """Find the samples that are not flight (module doc).

    Args:
        t: time [s] (T,).
        dt: sample period [s].
        thrust_acceleration: modelled thrust over mass T/m through the matched filter [m/s^2] (T,),
            NaN where the filter does not fit.
        specific_force: |a + g e3| of the SG-filtered measured acceleration [m/s^2] (T,), NaN likewise.
        height: above the ground plane [m] (T,), or None when z = 0 is not the ground.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        support = thrust_acceleration / specific_force
    supported = specific_force >= MIN_SUPPORTED_SPECIFIC_FORCE_M_S2
    level, spread = flight_support_level(np.where(supported, support, np.nan), dt)
    excluded = np.zeros(t.shape, dtype=bool)
    out: list[Exclusion] = []
    if np.isfinite(level):
        contact = supported & (support < CONTACT_SUPPORT_FRACTION * level)
        low, high = TRANSIENT_BAND_LIMITS
        band = level * float(np.clip(1.0 - TRANSIENT_SPREADS * spread, low, high))
        below_band = supported & (support < band)
        transient = _grow(contact, below_band) & ~contact
        if contact.any():
            out.append(exclusion(
                "ground_contact",
                f"the thrust provides less than {CONTACT_SUPPORT_FRACTION:g} of the specific force it provides in "
                f"flight (support ratio T/(m|a+g|) below {CONTACT_SUPPORT_FRACTION * level:.3f}, flight level "
                f"{level:.3f}): the ground carries the rest", contact, t, dt))
        if transient.any():
            out.append(exclusion(
                "takeoff_landing_transient",
                f"next to ground contact while the support ratio is still below the flight band ({band:.3f}, "
                f"{TRANSIENT_SPREADS:g} in-flight spreads of {100 * spread:.1f}% below the level): thrust ramping on "
                "the ground before lift-off or after touchdown", transient, t, dt))
        excluded |= contact | transient
    off = ~(thrust_acceleration > 0) & np.isfinite(thrust_acceleration) & ~excluded
    if off.any():
        out.append(exclusion("motors_off", "no thrust: the motors are off", off, t, dt))
        excluded |= off
    floor = (height < AIRBORNE_MIN_HEIGHT_M) & ~excluded if height is not None else np.zeros_like(excluded)
    if floor.any():
        out.append(exclusion("below_ground_plane", f"height below {AIRBORNE_MIN_HEIGHT_M:g} m above the ground plane",
                             floor, t, dt))
        excluded |= floor
    return Segmentation(excluded, tuple(out), level, spread)


def _grow(seed: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Samples of `allowed` (T,) connected to a `seed` sample through a run of `allowed` or seed samples."""
    region = seed | allowed
    grown = np.zeros_like(seed)
    for start, end in spans(region):
        if seed[start:end].any():
            grown[start:end] = True
    return grown
