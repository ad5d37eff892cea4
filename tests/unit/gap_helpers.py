"""Flight logs with known physics for the gap-tool tests, built by differential flatness (fast, exact).

A position trajectory p(t) is chosen; the thrust acceleration the vehicle must produce is
f = p'' + g e3 + d v - w (linear world-frame drag d, constant force w), and the attitude and
thrust follow from `attitude_from_acceleration`. Mocap-like noise is added to the positions.
"""

from __future__ import annotations

import numpy as np

from gcs.flightlog import FlightLog
from gcs.geometry import attitude_from_acceleration, rotation_to_quat

MASS_KG = 0.5
RATE_HZ = 100.0


def trajectory(kind: str, duration_s: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                              np.ndarray]:
    """t [s], position [m], velocity [m/s] and acceleration [m/s^2] (T, 3) of a named manoeuvre.

    "sway": smooth sines (up to ~1 m/s); "circle": a 1.5 m circle at `2 m/s` with a slow height wave;
    "hover": holding within centimetres; "steps": brisk height and horizontal steps (smoothed).
    """
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    phase = rng.uniform(0, 2 * np.pi, 3)
    if kind == "sway":
        w = np.array([1.0, 0.8, 0.7])
        amp = np.array([1.0, 0.6, 0.1])
    elif kind == "circle":
        w = np.array([2.0 / 1.5, 2.0 / 1.5, 0.5])
        amp = np.array([1.5, 1.5, 0.2])
        phase[1] = phase[0] + np.pi / 2
    elif kind == "hover":
        w = np.array([0.3, 0.25, 0.2])
        amp = np.array([0.02, 0.02, 0.01])
    elif kind == "steps":
        w = np.array([2.5, 2.1, 3.1])
        amp = np.array([0.5, 0.4, 0.3])
    else:
        raise ValueError(kind)
    position = amp * np.sin(w * t[:, None] + phase) + np.array([0.0, 0.0, 1.5])
    velocity = amp * w * np.cos(w * t[:, None] + phase)
    acceleration = -amp * w**2 * np.sin(w * t[:, None] + phase)
    return t, position, velocity, acceleration


def flatness_log(
    kind: str,
    rng: np.random.Generator,
    *,
    duration_s: float = 20.0,
    drag_1_s: float = 0.0,
    wind_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0),
    thrust_scale: float = 1.0,
    delay_s: float = 0.0,
    gust_m_s2: float = 0.0,
    noise_m: float = 1e-3,
    source: str = "flight.csv",
) -> FlightLog:
    """A log of `kind` whose physics has the given effects; the logged thrust is the command.

    thrust_scale k: the vehicle produces k x the command; delay_s: the command leads the thrust by
    this delay; gust_m_s2: RMS of a smooth random force (0.3-1 Hz) the vehicle rejects by tilting.
    """
    t, position, velocity, acceleration = trajectory(kind, duration_s, rng)
    force = np.array(wind_m_s2, dtype=float) - drag_1_s * velocity
    if gust_m_s2 > 0:
        gust = np.zeros_like(position)
        for f in rng.uniform(0.3, 1.0, 6):
            gust[:, :2] += np.sin(2 * np.pi * f * t[:, None] + rng.uniform(0, 2 * np.pi, 2))
        force = force + gust_m_s2 * gust / np.sqrt(np.mean(np.sum(gust**2, axis=1)))
    specific, R = attitude_from_acceleration(acceleration - force, np.full(t.shape, 0.3))
    command = MASS_KG * specific / thrust_scale
    if delay_s > 0:  # the vehicle's thrust at t is the command of t - delay: the command leads
        command = np.interp(t + delay_s, t, command)
    return FlightLog(
        t=t,
        position=position + rng.normal(0.0, noise_m, position.shape),
        quaternion=rotation_to_quat(R),
        thrust=command,
        meta={"mass": MASS_KG},
        source=source,
    )
