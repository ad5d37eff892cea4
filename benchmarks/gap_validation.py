"""Validation of `gcs gap diagnose` on flights from our Simulator (and rotorpy, see gap_rotorpy.py).

Each case switches on one effect (or none, or two) at random parameters, flies fit flights
(hover, steps, a circle at a random speed, a near-ground pass) and held-out flights
(lemniscate, steps, near-ground), downwash cases two stacked drones, with 1 mm mocap noise at
100 Hz, and runs the diagnosis without telling it the effect. Prints the confusion matrix of
the top effect, parameter recovery errors, held-out shrink above the noise floor and the
open-loop prediction errors.

Then the cases real flights bring and the 63 above do not (issue 14), flown with their own
random stream so the 63 stay as they were: a steady wind that leans the vehicle 15-30 deg
(3-6 m/s^2 of horizontal force), strong linear drag (d of 1-1.5 1/s) and logs that keep the
take-off from the ground and the landing back onto it (motors idle on the ground). Each must
give the right top effect (or none) and no refusal.

    .venv/bin/python benchmarks/gap_validation.py [--per-effect 5] [--seed 0] [--duration 30] [--extra 5]
"""

from __future__ import annotations

import argparse
import os
import pickle
import time
from collections import Counter
from pathlib import Path

import numpy as np

from gcs.flightlog import FlightLogError
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.effects import EFFECTS
from gcs.sim2real.synthetic import FlightJob, effects_config, fly, random_effect
from gcs.vehicle import load_vehicle

FIT = ("hover", "steps", "CIRCLE", "ground")
HOLDOUT = ("lemniscate", "steps", "ground")
STACKED_FIT = ("stacked", "steps")
STACKED_HOLDOUT = ("stacked", "stacked")
PAIRS = [("rotor_drag", "latency"), ("thrust_scale", "wind"), ("quadratic_drag", "battery_sag"),
         ("motor_lag", "ground_effect"), ("wind", "rotor_drag"), ("battery_sag", "latency")]
BATCH_AGENTS = 64


def key_error(name: str, truth: dict[str, float], fitted: dict[str, float]) -> float:
    """Relative error of the effect's key quantity (k - 1 for thrust_scale, |(ax, ay)| vector for wind)."""
    if name == "thrust_scale":
        return abs((fitted["k"] - 1) - (truth["k"] - 1)) / abs(truth["k"] - 1)
    if name == "wind":
        t, f = np.array([truth["ax"], truth["ay"]]), np.array([fitted["ax"], fitted["ay"]])
        return float(np.linalg.norm(f - t) / np.linalg.norm(t))
    key = EFFECTS[name].key
    return abs(fitted[key] - truth[key]) / abs(truth[key])


def build_cases(per_effect: int, nulls: int, rng: np.random.Generator) -> list[dict]:
    cases = []
    for name in EFFECTS:
        for _ in range(per_effect):
            cases.append({"truth": {name: random_effect(name, rng)}})
    for i in range(nulls):
        cases.append({"truth": {}, "stacked": i % 3 == 2})
    for a, b in PAIRS:
        cases.append({"truth": {a: random_effect(a, rng), b: random_effect(b, rng)}})
    circles = ("circle_slow", "circle_medium", "circle_fast")
    for i, case in enumerate(cases):
        stacked = case.get("stacked") or "downwash" in case["truth"]
        fit = STACKED_FIT if stacked else tuple(circles[i % 3] if p == "CIRCLE" else p for p in FIT)
        case["fit"], case["holdout"] = fit, (STACKED_HOLDOUT if stacked else HOLDOUT)
    return cases


TAKEOFF_LANDING_EFFECTS = ("none", "rotor_drag", "thrust_scale", "wind", "latency", "motor_lag")


def strong_effect(kind: str, rng: np.random.Generator) -> dict[str, dict[str, float]]:
    """A steady wind leaning the vehicle 15-30 deg, or a linear drag of 1-1.5 1/s."""
    if kind == "steady_wind":
        angle, magnitude = rng.uniform(0, 2 * np.pi), rng.uniform(3.0, 6.0)  # tan(15..30 deg) g = 2.6..5.7 m/s^2
        return {"wind": {"ax": magnitude * np.cos(angle), "ay": magnitude * np.sin(angle),
                         "az": rng.uniform(-0.1, 0.1)}}
    d = rng.uniform(1.0, 1.5)
    return {"rotor_drag": {"dx": d, "dy": d * rng.uniform(0.95, 1.05), "dz": rng.uniform(0.0, 0.1)}}


def build_extra_cases(per_kind: int, rng: np.random.Generator) -> list[dict]:
    """Steady-wind, strong-drag and take-off-and-landing-kept cases (module doc)."""
    cases = [{"kind": kind, "truth": strong_effect(kind, rng)} for kind in ("steady_wind", "strong_drag")
             for _ in range(per_kind)]
    for name in TAKEOFF_LANDING_EFFECTS:
        truth = {} if name == "none" else {name: random_effect(name, rng)}
        cases.append({"kind": "takeoff_landing", "truth": truth, "takeoff_landing": True})
    circles = ("circle_slow", "circle_medium", "circle_fast")
    for i, case in enumerate(cases):
        circle = "circle_fast" if case["kind"] == "strong_drag" else circles[i % 3]
        case["fit"] = tuple(circle if p == "CIRCLE" else p for p in FIT)
        case["holdout"] = HOLDOUT
    return cases


def fly_cases(cases: list[dict], duration_s: float, rng: np.random.Generator) -> None:
    vehicle = load_vehicle("nuswarm")
    jobs, owners = [], []
    for i, case in enumerate(cases):
        config = effects_config(case["truth"]) if case["truth"] else None
        for role in ("fit", "holdout"):
            for j, pattern in enumerate(case[role]):
                jobs.append(FlightJob(pattern, config, f"case{i}-{role}{j}-{pattern}",
                                      takeoff_landing=case.get("takeoff_landing", False)))
                owners.append((i, role))
    for case in cases:
        case["logs"] = {"fit": [], "holdout": []}
    start = 0
    while start < len(jobs):
        agents, stop = 0, start
        while stop < len(jobs) and agents < BATCH_AGENTS:
            agents += 2 if jobs[stop].pattern == "stacked" else 1
            stop += 1
        logs = fly(vehicle, jobs[start:stop], rng=rng, duration_s=duration_s)
        for (i, role), group in zip(owners[start:stop], logs, strict=True):
            cases[i]["logs"][role].append(group)
        start = stop


def evaluate(cases: list[dict]) -> None:
    vehicle = load_vehicle("nuswarm")
    labels = ["none", *EFFECTS]
    confusion: Counter[tuple[str, str]] = Counter()
    errors: dict[str, list[float]] = {n: [] for n in EFFECTS}
    shrinks, pairs_found, runtimes = [], [], []
    prediction: dict[str, list[tuple[float, float]]] = {}
    for case in cases:
        t0 = time.perf_counter()
        result = diagnose(case["logs"]["fit"], case["logs"]["holdout"], vehicle=vehicle)
        runtimes.append(time.perf_counter() - t0)
        truth = case["truth"]
        top = result.selected[0] if result.selected else "none"
        doc = result.to_json()
        if len(truth) <= 1:
            confusion[(next(iter(truth), "none"), top)] += 1
        else:
            pairs_found.append(set(result.selected[: len(truth) + 1]) >= set(truth))
        for name, params in truth.items():
            if name in result.selected:
                errors[name].append(key_error(name, params, result.selection.final.effect_params(name)))
        if truth:
            floor = doc["gap"]["noise_floor"] ** 2
            before, after = doc["gap"]["holdout"]["before"] ** 2, doc["gap"]["holdout"]["after"] ** 2
            if before > 2 * floor:
                shrinks.append(1 - max(after - floor, 0.0) / (before - floor))
            for horizon, values in doc["prediction"].items():
                prediction.setdefault(horizon, []).append((values["before"], values["after"]))
        if top != next(iter(truth), "none") and len(truth) <= 1:
            print(f"  miss: truth {truth} -> selected {result.selected} {doc['selected']}")

    print("\nConfusion matrix (rows: true effect, columns: top selected effect)")
    short = {n: n[:6] for n in labels}
    print(" " * 16 + " ".join(f"{short[c]:>6s}" for c in labels))
    for r in labels:
        print(f"{r:>15s} " + " ".join(f"{confusion[(r, c)]:6d}" for c in labels))
    singles = sum(v for (r, _), v in confusion.items() if r != "none")
    correct = sum(v for (r, c), v in confusion.items() if r == c and r != "none")
    nulls = sum(v for (r, _), v in confusion.items() if r == "none")
    null_ok = confusion[("none", "none")]
    print(f"\ncorrect top effect on single-effect flights: {correct}/{singles} = {correct / max(singles, 1):.1%}")
    print(f"'nothing significant' on null flights: {null_ok}/{nulls} = {null_ok / max(nulls, 1):.1%}")
    print(f"two-effect flights with both effects selected: {sum(pairs_found)}/{len(pairs_found)}")
    print("\nKey parameter recovery (relative error, when selected): median / max / within 15%")
    for name, values in errors.items():
        if values:
            v = np.array(values)
            print(f"  {name:15s} {np.median(v):6.1%} {v.max():6.1%}  {np.mean(v <= 0.15):.0%} of {v.size}")
    s = np.array(shrinks)
    print(f"\nheld-out residual above the noise floor reduced by: median {np.median(s):.1%}, min {s.min():.1%}, "
          f">= 70% in {np.mean(s >= 0.7):.0%} of {s.size} effect flights")
    for horizon, values in prediction.items():
        v = np.array(values)
        print(f"open-loop position error at {horizon}: median {np.median(v[:, 0]):.4f} m -> {np.median(v[:, 1]):.4f} m")
    print(f"diagnosis runtime per case: median {np.median(runtimes):.2f} s, max {np.max(runtimes):.2f} s")


def evaluate_extra(cases: list[dict]) -> None:
    """Right top effect (or none) and no refusal, per kind of extra case."""
    vehicle = load_vehicle("nuswarm")
    tally: dict[str, list[bool]] = {}
    errors: dict[str, list[float]] = {}
    for case in cases:
        truth = case["truth"]
        expected = next(iter(truth), "none")
        try:
            result = diagnose(case["logs"]["fit"], case["logs"]["holdout"], vehicle=vehicle)
        except FlightLogError as refusal:
            print(f"  REFUSED ({case['kind']}, truth {truth}): {refusal}")
            tally.setdefault(case["kind"], []).append(False)
            continue
        top = result.selected[0] if result.selected else "none"
        tally.setdefault(case["kind"], []).append(top == expected)
        if expected != "none" and expected in result.selected:
            error = key_error(expected, truth[expected], result.selection.final.effect_params(expected))
            errors.setdefault(case["kind"], []).append(error)
        if top != expected:
            print(f"  miss ({case['kind']}): truth {truth} -> selected {result.to_json()['selected']}")
    print("\nCases real flights bring (right top effect, no refusal; key parameter error median / max):")
    labels = {"steady_wind": "steady wind leaning 15-30 deg (3-6 m/s^2)",
              "strong_drag": "strong linear drag d 1-1.5 1/s",
              "takeoff_landing": "take-off and landing kept in the logs"}
    for kind, hits in tally.items():
        v = np.array(errors.get(kind, [np.nan]))
        print(f"  {labels[kind]:45s} {sum(hits)}/{len(hits)}   key error {np.nanmedian(v):.1%} / {np.nanmax(v):.1%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-effect", type=int, default=5)
    parser.add_argument("--nulls", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--extra", type=int, default=5, help="steady-wind and strong-drag cases each (0: none)")
    parser.add_argument("--cache", type=Path, help="pickle of flown cases: reused if present, else written")
    args = parser.parse_args()
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    cached = pickle.loads(args.cache.read_bytes()) if args.cache and args.cache.exists() else None
    cases, extra = cached if isinstance(cached, tuple) else (cached, None)
    if cases is None:
        rng = np.random.default_rng(args.seed)
        cases = build_cases(args.per_effect, args.nulls, rng)
        t0 = time.perf_counter()
        fly_cases(cases, args.duration, rng)
        print(f"{len(cases)} cases flown in {time.perf_counter() - t0:.0f} s")
    if extra is None:
        extra_rng = np.random.default_rng(args.seed + 1)  # its own stream: the cases above stay as they were
        extra = build_extra_cases(args.extra, extra_rng) if args.extra else []
        t0 = time.perf_counter()
        fly_cases(extra, args.duration, extra_rng)
        print(f"{len(extra)} extra cases flown in {time.perf_counter() - t0:.0f} s")
    if args.cache:
        args.cache.write_bytes(pickle.dumps((cases, extra)))
    evaluate(cases)
    if extra:
        evaluate_extra(extra)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
