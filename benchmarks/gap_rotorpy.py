"""Validation of `gcs gap diagnose` on flights from rotorpy, a simulator we did not write.

rotorpy's Crazyflie model flown by rotorpy's own SE3 controller (100 Hz, command held between
control ticks), logged with 1 mm mocap noise. Effects: its rotor drag (k_d, "H force",
dx = 4 w_hover k_d / m), its parasitic drag (c_D on all axes, c = c_D / m) and its motor lag
(tau_m on rotor speeds, which is a thrust lag of the same time constant for small signals).
Null flights set k_d = k_z = c_D = k_h = 0 and tau_m = 1 ms. The tool gets no vehicle config:
its nominal model is a = R e3 T/m - g e3 with the mass of the sidecar. Changing a parameter in
both the vehicle and the controller would cancel out, so only the vehicle's parameters change.

    .venv/bin/python benchmarks/gap_rotorpy.py [--per-effect 5] [--nulls 5]
"""

from __future__ import annotations

import argparse
import copy
import time
from collections import Counter

import numpy as np
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.crazyflie_params import quad_params as crazyflie
from rotorpy.vehicles.multirotor import Multirotor

from gcs.flightlog import FlightLog
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.synthetic import pattern_references

DT = 0.01
FIT = ("steps", "circle_medium")
HOLDOUT = ("lemniscate", "steps")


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


def fly_rotorpy(vehicle_params: dict, pattern: str, duration_s: float, rng: np.random.Generator) -> FlightLog:
    reference = pattern_references(pattern, rng)[0]
    controller = SE3Control(base_params())  # the controller keeps the nominal parameters
    start = reference.sample(0.0).position
    w0 = hover_speed(vehicle_params)
    state = {"x": start.copy(), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3),
             "wind": np.zeros(3), "rotor_speeds": np.full(4, w0)}
    vehicle = Multirotor(vehicle_params, initial_state=state, control_abstraction="cmd_motor_speeds",
                         integrator_kwargs={"method": "RK45", "max_step": 0.005})
    count = int(duration_s / DT)
    p, q, thrust = np.zeros((count, 3)), np.zeros((count, 4)), np.zeros(count)
    for k in range(count):
        s = reference.sample(k * DT)
        flat = {"x": s.position, "x_dot": s.velocity, "x_ddot": s.acceleration, "x_dddot": s.jerk,
                "x_ddddot": np.zeros(3), "yaw": float(s.yaw), "yaw_dot": float(s.yaw_rate), "yaw_ddot": 0.0}
        control = controller.update(k * DT, state, flat)
        p[k] = state["x"]
        q[k] = np.r_[state["q"][3], state["q"][:3]]  # rotorpy is xyzw; the log is wxyz
        thrust[k] = control["cmd_thrust"]
        state = vehicle.step(state, control, DT)
    p += rng.normal(0, 1e-3, p.shape)
    return FlightLog(t=np.arange(count) * DT, position=p, quaternion=q, thrust=thrust,
                     meta={"mass": vehicle_params["mass"]}, source=f"rotorpy-{pattern}.csv")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-effect", type=int, default=5)
    parser.add_argument("--nulls", type=int, default=5)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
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
    for name, values in errors.items():
        v = np.array(values)
        print(f"  {name:15s} key parameter error median {np.median(v):.1%}, max {v.max():.1%}")


if __name__ == "__main__":
    main()
