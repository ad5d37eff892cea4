"""Tracking benchmark: the Gestelt circle on the NUSwarm model, every controller.

Gestelt (DESIGN §3) flew a circle of radius 1.5 m at 13.5 m/s^2 (4.5 m/s, 3 rad/s) on
the real NUSwarm with RPT and rotor-drag compensation, with a maximum error of 0.16 m.
Here the same circle is flown in the simulator (500 Hz physics, the vehicle's rotor drag
on) with the controllers at 50 Hz (and the geometric one also at 500 Hz, since its
torque is held between updates). The vehicle starts at rest on the circle; the reference
ramps its angular rate from 0 to 3 rad/s (quintic smoothstep, `Circle.ramp_time_s`);
errors are measured over whole laps after one settling lap at full speed, at the
control ticks (sampling every 500 Hz physics step changes the RPT figures by < 1 mm).
On this model RPT's residual error is mostly the rotor rolling moment (the simulator's
Gazebo form adds the four rotors' moments), not the drag: with k_roll = 0 it is ~2 cm.

Run: `.venv/bin/python benchmarks/tracking.py [--laps 3] [--rates 50 500]`. Exits 1 if RPT
with compensation exceeds 0.16 m maximum error or is not better than RPT without it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.control import load_controller_config, make_controller
from gcs.control.references import Circle
from gcs.headless.loop import fly
from gcs.sim_agents import Simulator
from gcs.types import QuadState
from gcs.vehicle import VehicleConfig, load_vehicle

CIRCLE_RADIUS_M = 1.5
CIRCLE_MAX_ACCELERATION_M_S2 = 13.5
CIRCLE_HEIGHT_M = 1.5
RAMP_TIME_S = 3.0
"""Time for the reference to reach 3 rad/s from rest [s]."""
SETTLING_LAPS = 1
PAPER_MAX_ERROR_M = 0.16
"""Gestelt's real-flight maximum error on this circle [m]."""
PHYSICS_RATE_HZ = 500.0
CONTROL_RATE_HZ = 50.0


@dataclass(frozen=True)
class TrackingResult:
    """Errors of one run over the measured laps [m]."""

    label: str
    control_rate_hz: float
    max_error_m: float
    rms_error_m: float


def gestelt_circle() -> Circle:
    """The Gestelt circle, starting from rest at (r, 0, h)."""
    return Circle(
        radius_m=CIRCLE_RADIUS_M,
        centre=(0.0, 0.0, CIRCLE_HEIGHT_M),
        max_acceleration_m_s2=CIRCLE_MAX_ACCELERATION_M_S2,
        ramp_time_s=RAMP_TIME_S,
    )


def hovering_start(vehicle: VehicleConfig, position: np.ndarray) -> QuadState:
    """At rest at `position` (3,) with the rotors at hover speed (no spin-up transient)."""
    state = QuadState.at_rest(position[None, :])
    return dataclasses.replace(state, rotor_speeds=np.full((1, 4), vehicle.hover_rotor_speed_rad_s))


def track_circle(
    controller: str,
    config: Mapping[str, Any] | None = None,
    *,
    control_rate_hz: float = CONTROL_RATE_HZ,
    laps: int = 3,
    vehicle: VehicleConfig | None = None,
    label: str | None = None,
) -> TrackingResult:
    """Fly the Gestelt circle with one controller and return the errors over `laps` laps.

    Args:
        controller: registered controller name.
        config: overrides merged into the shipped `configs/controllers/<name>.yaml`.
        control_rate_hz: controller rate [Hz]; the command is held between updates.
        laps: measured laps after the ramp and one settling lap.
        vehicle: default NUSwarm.
        label: row name in the table.
    """
    vehicle = vehicle or load_vehicle("nuswarm")
    circle = gestelt_circle()
    reference = circle.for_agents(position_offsets=np.zeros((1, 3)))
    simulator = Simulator(
        vehicle, 1, rate_hz=PHYSICS_RATE_HZ, initial_state=hovering_start(vehicle, circle.start_position)
    )
    gains = load_controller_config(controller).model_dump()
    gains.update(config or {})
    tracker = make_controller(controller, simulator.params, gains)
    measure_from_s = RAMP_TIME_S + SETTLING_LAPS * circle.period_s
    duration_s = measure_from_s + laps * circle.period_s
    record = fly(simulator, tracker, reference.sample, duration_s, control_rate_hz=control_rate_hz)
    error = record.position_error()[:, 0]
    window = record.t >= measure_from_s - 1e-9
    return TrackingResult(
        label=label or controller,
        control_rate_hz=control_rate_hz,
        max_error_m=float(np.max(error[window])),
        rms_error_m=float(math.sqrt(np.mean(error[window] ** 2))),
    )


def run(laps: int, rates: Sequence[float]) -> list[TrackingResult]:
    """Every row of the benchmark table."""
    rows = [
        track_circle("rpt", label="RPT, drag compensation", laps=laps),
        track_circle("rpt", {"drag_compensation": False}, label="RPT, no compensation", laps=laps),
        track_circle("pd", label="PD (PD-shapes)", laps=laps),
        track_circle("pd", {"thrust_tilt_compensation": True}, label="PD, tilt-compensated u1", laps=laps),
        track_circle("bounded", label="bounded (APF-3D)", laps=laps),
    ]
    rows += [track_circle("geometric", label="geometric SE(3)", control_rate_hz=rate, laps=laps) for rate in rates]
    rows.append(
        track_circle(
            "geometric",
            load_controller_config("geometric", "geometric_igcsf").model_dump(),
            label="geometric, IGCSF gains",
            control_rate_hz=max(rates),
            laps=laps,
        )
    )
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laps", type=int, default=3, help="measured laps (default 3)")
    parser.add_argument(
        "--rates", type=float, nargs="+", default=[CONTROL_RATE_HZ, PHYSICS_RATE_HZ], help="geometric rates [Hz]"
    )
    args = parser.parse_args(argv)
    circle = gestelt_circle()
    print(
        f"Gestelt circle: r = {circle.radius_m} m, {circle.speed:.2f} m/s, {abs(circle.rate_rad_s):.2f} rad/s, "
        f"NUSwarm, physics {PHYSICS_RATE_HZ:.0f} Hz, {args.laps} laps after {RAMP_TIME_S} s ramp + "
        f"{SETTLING_LAPS} lap"
    )
    rows = run(args.laps, args.rates)
    print(f"{'controller':<26} {'rate [Hz]':>9} {'max [m]':>9} {'rms [m]':>9}")
    for row in rows:
        print(f"{row.label:<26} {row.control_rate_hz:>9.0f} {row.max_error_m:>9.3f} {row.rms_error_m:>9.3f}")
    compensated, uncompensated = rows[0], rows[1]
    failures = []
    if compensated.max_error_m > PAPER_MAX_ERROR_M:
        failures.append(f"RPT with compensation: {compensated.max_error_m:.3f} m > {PAPER_MAX_ERROR_M} m")
    if compensated.max_error_m >= uncompensated.max_error_m:
        failures.append("drag compensation does not lower the maximum error")
    for failure in failures:
        print(f"FAIL: {failure}", file=sys.stderr)
    if not failures:
        print(f"OK: RPT with compensation within {PAPER_MAX_ERROR_M} m and better than without")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
