"""Validation of `gcs gap diagnose` on flights from rotorpy, a simulator we did not write.

rotorpy's Crazyflie model flown by rotorpy's own SE3 controller (100 Hz, command held between
control ticks), logged with 1 mm mocap noise. Effects: its rotor drag (k_d, "H force",
dx = 4 w_hover k_d / m), its parasitic drag (c_D on all axes, c = c_D / m) and its motor lag
(tau_m on rotor speeds, which is a thrust lag of the same time constant for small signals).
Null flights set k_d = k_z = c_D = k_h = 0 and tau_m = 1 ms. The tool gets no vehicle config:
its nominal model is a = R e3 T/m - g e3 with the mass of the sidecar. Changing a parameter in
both the vehicle and the controller would cancel out, so only the vehicle's parameters change.

Then the cases real flights bring (issue 14), `--extra` draws each: a steady wind leaning the
vehicle 15-30 deg (a constant horizontal force of 3-6 m/s^2 added to rotorpy's weight vector),
strong rotor drag (d 1-1.5 1/s), and flights with rotorpy's ground contact on that start on the
ground with the motors idling, take off, fly, land and idle again, all kept in the logs
(`gcs.sim2real.synthetic.TakeoffLanding`, rotor drag switched on). And a 50-80 ms motor lag flown
with ordinary manoeuvres only (hover and circle to fit, lemniscate and hover held out, no steps):
the tool must find it or say these flights cannot show it, never that it is absent.

The defaults (3 draws per effect, 3 null flights, 15 s, 2 extra draws) are the figures of
docs/sim2real.md §7.

    .venv/bin/python benchmarks/gap_rotorpy.py [--per-effect 3] [--nulls 3] [--duration 15] [--extra 2]
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from collections import Counter

import numpy as np
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.crazyflie_params import quad_params as crazyflie
from rotorpy.vehicles.multirotor import Multirotor

from gcs.flightlog import FlightLog, FlightLogError
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.synthetic import CLIMB_S, GROUND_S, IDLE_THRUST_FRACTION, TakeoffLanding, pattern_references

DT = 0.01
FIT = ("steps", "circle_medium")
HOLDOUT = ("lemniscate", "steps")
ORDINARY_FIT = ("hover", "circle_medium")
ORDINARY_HOLDOUT = ("lemniscate", "hover")
TAKEOFF_LANDING_S = 24.0
"""Flights with take-off and landing kept are longer: 9 s of them are on the ground, climbing or descending."""


def base_params() -> dict:
    params = copy.deepcopy(crazyflie)
    params.update(k_d=0.0, k_z=0.0, k_h=0.0, k_flap=0.0, c_Dx=0.0, c_Dy=0.0, c_Dz=0.0, tau_m=0.001)
    return params


def hover_speed(params: dict) -> float:
    return float(np.sqrt(params["mass"] * 9.81 / (4 * params["k_eta"])))


def with_effect(name: str, rng: np.random.Generator) -> tuple[dict, dict[str, float]]:
    params = base_params()
    if name == "rotor_drag":
        d = rng.uniform(0.2, 0.6)
        params["k_d"] = d * params["mass"] / (4 * hover_speed(params))
        return params, {"dx": d}
    if name == "quadratic_drag":
        c = rng.uniform(0.04, 0.15)
        params.update(c_Dx=c * params["mass"], c_Dy=c * params["mass"], c_Dz=c * params["mass"])
        return params, {"c": c}
    if name == "motor_lag":
        tau = rng.uniform(0.03, 0.08)
        params["tau_m"] = tau
        return params, {"tau": tau}
    return params, {}


def strong_effect(kind: str, rng: np.random.Generator) -> tuple[dict, dict[str, float], np.ndarray]:
    """(vehicle parameters, truth, constant force [m/s^2]) of a steady-wind or strong-drag case."""
    params = base_params()
    if kind == "steady_wind":
        angle, magnitude = rng.uniform(0, 2 * np.pi), rng.uniform(3.0, 6.0)  # a 15-30 deg lean
        force = np.array([magnitude * np.cos(angle), magnitude * np.sin(angle), 0.0])
        return params, {"ax": float(force[0]), "ay": float(force[1])}, force
    d = rng.uniform(1.0, 1.5)
    params["k_d"] = d * params["mass"] / (4 * hover_speed(params))
    return params, {"dx": d}, np.zeros(3)


def fly_rotorpy(
    vehicle_params: dict, pattern: str, duration_s: float, rng: np.random.Generator, *,
    force_m_s2: np.ndarray | None = None, takeoff_landing: bool = False,
) -> FlightLog:
    reference = pattern_references(pattern, rng)[0]
    if takeoff_landing:
        reference = TakeoffLanding(reference, pattern_s=duration_s - 2.0 * (GROUND_S + CLIMB_S), ground_s=GROUND_S,
                                   climb_s=CLIMB_S)
    controller = SE3Control(base_params())  # the controller keeps the nominal parameters
    start = reference.sample(0.0).position
    w0 = hover_speed(vehicle_params)
    idle_speed = float(np.sqrt(IDLE_THRUST_FRACTION) * w0)
    state = {"x": start.copy(), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3),
             "wind": np.zeros(3), "rotor_speeds": np.full(4, idle_speed if takeoff_landing else w0)}
    vehicle = Multirotor(vehicle_params, initial_state=state, control_abstraction="cmd_motor_speeds",
                         integrator_kwargs={"method": "RK45", "max_step": 0.005}, enable_ground=takeoff_landing)
    if force_m_s2 is not None:
        vehicle.weight = vehicle.weight + vehicle.mass * force_m_s2  # a constant force: rotorpy adds weight to Ftot
    count = int(duration_s / DT)
    p, q, thrust = np.zeros((count, 3)), np.zeros((count, 4)), np.zeros(count)
    for k in range(count):
        s = reference.sample(k * DT)
        flat = {"x": s.position, "x_dot": s.velocity, "x_ddot": s.acceleration, "x_dddot": s.jerk,
                "x_ddddot": np.zeros(3), "yaw": float(s.yaw), "yaw_dot": float(s.yaw_rate), "yaw_ddot": 0.0}
        control = controller.update(k * DT, state, flat)
        if isinstance(reference, TakeoffLanding) and reference.idle(k * DT):
            control = {**control, "cmd_motor_speeds": np.full(4, idle_speed),
                       "cmd_thrust": 4 * vehicle_params["k_eta"] * idle_speed**2}
        p[k] = state["x"]
        q[k] = np.r_[state["q"][3], state["q"][:3]]  # rotorpy is xyzw; the log is wxyz
        thrust[k] = control["cmd_thrust"]
        state = vehicle.step(state, control, DT)
    p += rng.normal(0, 1e-3, p.shape)
    return FlightLog(t=np.arange(count) * DT, position=p, quaternion=q, thrust=thrust,
                     meta={"mass": vehicle_params["mass"]}, source=f"rotorpy-{pattern}.csv")


def run_extra(per_kind: int, duration_s: float, rng: np.random.Generator) -> None:
    """Steady wind, strong drag, take-off and landing kept: right top effect, no refusal (module doc)."""
    results: dict[str, list[bool]] = {}
    for kind in ("steady_wind", "strong_drag", "takeoff_landing", "lag_ordinary_manoeuvres"):
        for _ in range(per_kind):
            force, seconds, patterns = None, duration_s, (FIT, HOLDOUT)
            if kind == "takeoff_landing":
                params, truth = with_effect("rotor_drag", rng)
                expected, seconds = "rotor_drag", TAKEOFF_LANDING_S
            elif kind == "lag_ordinary_manoeuvres":
                params, truth = base_params(), {"tau": rng.uniform(0.05, 0.08)}
                params["tau_m"] = truth["tau"]
                expected, patterns = "motor_lag", (ORDINARY_FIT, ORDINARY_HOLDOUT)
            else:
                params, truth, force = strong_effect(kind, rng)
                expected = "wind" if kind == "steady_wind" else "rotor_drag"
            kept = kind == "takeoff_landing"
            fit = [[fly_rotorpy(params, p, seconds, rng, force_m_s2=force, takeoff_landing=kept)] for p in patterns[0]]
            hold = [[fly_rotorpy(params, p, seconds, rng, force_m_s2=force, takeoff_landing=kept)] for p in patterns[1]]
            try:
                result = diagnose(fit, hold)
            except FlightLogError as refusal:
                print(f"  {kind:15s} REFUSED: {refusal}", flush=True)
                results.setdefault(kind, []).append(False)
                continue
            top = result.selected[0] if result.selected else "none"
            fitted = result.selection.final.effect_params(top) if top != "none" else {}
            status = {o["effect"]: o["status"] for o in result.observability}
            if kind == "lag_ordinary_manoeuvres":  # found, or honestly unobservable: never "absent"
                results.setdefault(kind, []).append(top == expected or status[expected] != "absent")
            else:
                results.setdefault(kind, []).append(top == expected)
            print(f"  {kind:15s} truth {truth} -> {result.selected} "
                  f"{ {k: round(v, 4) for k, v in fitted.items()} } ({expected}: {status[expected]})", flush=True)
    for kind, hits in results.items():
        rule = "found or reported unobservable" if kind == "lag_ordinary_manoeuvres" else "right top effect, no refusal"
        print(f"{kind}: {rule} {sum(hits)}/{len(hits)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-effect", type=int, default=3)
    parser.add_argument("--nulls", type=int, default=3)
    parser.add_argument("--duration", type=float, default=15.0)
    parser.add_argument("--extra", type=int, default=2, help="draws of each extra case (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rng = np.random.default_rng(args.seed)
    names = ["rotor_drag", "quadratic_drag", "motor_lag"] * args.per_effect + ["none"] * args.nulls
    confusion: Counter[tuple[str, str]] = Counter()
    errors: dict[str, list[float]] = {}
    t0 = time.perf_counter()
    for name in names:
        params, truth = with_effect(name, rng)
        fit = [[fly_rotorpy(params, p, args.duration, rng)] for p in FIT]
        hold = [[fly_rotorpy(params, p, args.duration, rng)] for p in HOLDOUT]
        result = diagnose(fit, hold)
        top = result.selected[0] if result.selected else "none"
        confusion[(name, top)] += 1
        if name != "none" and name in result.selected:
            key = next(iter(truth))
            estimate = result.selection.final.effect_params(name)[key]
            errors.setdefault(name, []).append(abs(estimate - truth[key]) / truth[key])
        print(f"  {name:15s} truth {truth} -> {result.selected} "
              f"{ {k: round(v, 4) for k, v in result.params.items()} }", flush=True)
    print(f"{len(names)} rotorpy cases in {time.perf_counter() - t0:.0f} s")
    labels = ["none", "rotor_drag", "quadratic_drag", "motor_lag"]
    found = sorted({c for _, c in confusion} - set(labels))
    columns = labels + found
    print(" " * 16 + " ".join(f"{c[:8]:>8s}" for c in columns))
    for r in labels:
        print(f"{r:>15s} " + " ".join(f"{confusion[(r, c)]:8d}" for c in columns))
    singles = sum(v for (r, _), v in confusion.items() if r != "none")
    correct = sum(v for (r, c), v in confusion.items() if r == c and r != "none")
    print(f"correct top effect: {correct + confusion[('none', 'none')]}/{len(names)} "
          f"({correct}/{singles} effects, {confusion[('none', 'none')]}/{args.nulls} null clean)")
    for name, values in errors.items():
        v = np.array(values)
        print(f"  {name:15s} key parameter error median {np.median(v):.1%}, max {v.max():.1%}")
    if args.extra:
        t0 = time.perf_counter()
        run_extra(args.extra, args.duration, np.random.default_rng(args.seed + 1))
        print(f"extra cases in {time.perf_counter() - t0:.0f} s")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
