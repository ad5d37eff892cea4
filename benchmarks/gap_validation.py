"""Validation of `gcs gap diagnose` on flights from our Simulator (and rotorpy, see gap_rotorpy.py).

Each case switches on one effect (or none, or two) at random parameters, flies fit flights
(hover, steps, a circle at a random speed, a near-ground pass) and held-out flights
(lemniscate, steps, near-ground), downwash cases two stacked drones, with 1 mm mocap noise at
100 Hz, and runs the diagnosis without telling it the effect. Prints the confusion matrix of
the top effect, parameter recovery errors, held-out shrink above the noise floor and the
open-loop prediction errors.

    .venv/bin/python benchmarks/gap_validation.py [--per-effect 5] [--seed 0] [--duration 30]
"""

from __future__ import annotations

import argparse
import pickle
import time
from collections import Counter
from pathlib import Path

import numpy as np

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


def fly_cases(cases: list[dict], duration_s: float, rng: np.random.Generator) -> None:
    vehicle = load_vehicle("nuswarm")
    jobs, owners = [], []
    for i, case in enumerate(cases):
        config = effects_config(case["truth"]) if case["truth"] else None
        for role in ("fit", "holdout"):
            for j, pattern in enumerate(case[role]):
                jobs.append(FlightJob(pattern, config, f"case{i}-{role}{j}-{pattern}"))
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-effect", type=int, default=5)
    parser.add_argument("--nulls", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--cache", type=Path, help="pickle of flown cases: reused if present, else written")
    args = parser.parse_args()
    if args.cache and args.cache.exists():
        cases = pickle.loads(args.cache.read_bytes())
    else:
        rng = np.random.default_rng(args.seed)
        cases = build_cases(args.per_effect, args.nulls, rng)
        t0 = time.perf_counter()
        fly_cases(cases, args.duration, rng)
        print(f"{len(cases)} cases flown in {time.perf_counter() - t0:.0f} s")
        if args.cache:
            args.cache.write_bytes(pickle.dumps(cases))
    evaluate(cases)


if __name__ == "__main__":
    main()
