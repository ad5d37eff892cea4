"""The gap tool on real flight logs (../shared/data): what it selects, with intervals, against what is known.

- crazyflie/: real Crazyflie flights (MIT, IMRCLab/crazyswarm2-tools). truth.json has a least-squares
  thrust scale k per flight: 1.43-1.54 for the upgraded propellers flown with the stock thrust model,
  1.03-1.08 for the stock ones (k folds thrust model and the controller's mass setting). File sets:
  pairs of flights of one hardware (fit one, hold out the other) and each flight split in halves
  (fit the first half, hold out the second).
- px4-sih/: real PX4 (SITL, SIH) flights with linear drag d = SIH_KDV / SIH_MASS = 0.3 1/s and a
  motor time constant SIH_T_TAU; the raw ULogs, take-off and landing included, converted like
  `gcs import-ulog` does (mass SIH_MASS). Fit on the circles, hold out the lemniscate; and hover +
  steps against a circle.
- ulog/: the four PX4 sample logs (each its own fit and held-out log: no held-out claim, only that
  the tool gives an answer, not a refusal).

Prints one row per file set: selected effects with 95 % intervals, alternatives, held-out residual
before -> after, what truth.json expects and whether the result meets it.

    .venv/bin/python benchmarks/gap_real.py
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs.flightlog import FlightLog, FlightLogError, read_flight_log
from gcs.sim2real.diagnose import Diagnosis, NoAnalysableFlightError, diagnose
from gcs.sim2real.inputs import load_analysable, split_halves

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CRAZYFLIE_PAIRS = [("log09", "log24"), ("log24", "log09"), ("log160", "log178"), ("log178", "log160"),
                   ("log201", "log183"), ("log183", "log201")]
THRUST_SCALE_TOLERANCE = 0.10
DRAG_TOLERANCE = 0.20
SIH_MASS_KG = 1.0
SAMPLE_ULOG_MASS_KG = 1.5


@dataclass(frozen=True)
class FileSet:
    """One row: fit and held-out logs, what is expected, and how to check it."""

    name: str
    fit: list[FlightLog]
    holdout: list[FlightLog]
    expected: str
    check: Callable[[dict[str, Any]], str]
    unanalysed: tuple = ()


def thrust_scale_check(truth_k: float) -> Callable[[dict[str, Any]], str]:
    """k within 10 % of truth as the selected thrust_scale, or thrust_scale reported with its alternatives."""

    def check(doc: dict[str, Any]) -> str:
        selected = {e["effect"]: e for e in doc["selected"]}
        alternatives = {a["effect"]: a for a in doc["alternatives"]}
        if "thrust_scale" in selected:
            k = selected["thrust_scale"]["params"]["k"]
            verdict = "yes" if abs(k / truth_k - 1) <= THRUST_SCALE_TOLERANCE else "NO"
            others = f", alternatives {', '.join(alternatives)}" if alternatives else ""
            return f"{verdict}: thrust_scale k {k:.3f} ({100 * (k / truth_k - 1):+.0f}%){others}"
        if "thrust_scale" in alternatives:
            k = alternatives["thrust_scale"]["params"]["k"]
            close = "within" if abs(k / truth_k - 1) <= THRUST_SCALE_TOLERANCE else "NOT within"
            return (f"ambiguous: thrust_scale k {k:.3f} ({close} 10%) reported as the alternative of "
                    f"{alternatives['thrust_scale']['instead_of']}")
        return "NO: thrust_scale neither selected nor an alternative"

    return check


def null_check(truth_k: float) -> Callable[[dict[str, Any]], str]:
    """Stock hardware: |k - 1| small; a selected thrust_scale should be near truth."""

    def check(doc: dict[str, Any]) -> str:
        selected = {e["effect"]: e for e in doc["selected"]}
        if "thrust_scale" in selected:
            k = selected["thrust_scale"]["params"]["k"]
            return f"thrust_scale k {k:.3f} ({100 * (k / truth_k - 1):+.0f}% of truth)"
        return "no thrust_scale selected" + (" (truth |k-1| <= 0.08)" if abs(truth_k - 1) <= 0.08 else "")

    return check


def drag_check(expected_d: float) -> Callable[[dict[str, Any]], str]:
    def check(doc: dict[str, Any]) -> str:
        selected = {e["effect"]: e for e in doc["selected"]}
        if "rotor_drag" not in selected:
            return "NO: rotor_drag not selected"
        params, intervals = selected["rotor_drag"]["params"], selected["rotor_drag"]["intervals"]
        ok = all(abs(params[k] / expected_d - 1) <= DRAG_TOLERANCE for k in ("dx", "dy"))
        inside = all(intervals[k][0] <= expected_d <= intervals[k][1] for k in ("dx", "dy"))
        return (f"{'yes' if ok else 'NO'}: dx {params['dx']:.3f}, dy {params['dy']:.3f} within 20% of "
                f"{expected_d:g}; truth {'inside' if inside else 'outside'} the intervals")

    return check


def answered(doc: dict[str, Any]) -> str:
    return "answered (no refusal)"


def crazyflie_sets() -> list[FileSet]:
    folder = DATA / "crazyflie"
    truth = json.loads((folder / "truth.json").read_text())
    logs = {name: read_flight_log(folder / f"{name}.csv") for name in sorted({n for p in CRAZYFLIE_PAIRS for n in p})}

    def expectation(name: str) -> tuple[str, Callable[[dict[str, Any]], str]]:
        entry = truth[f"{name}.csv"]
        k, use = entry["k"], entry["suggested_use"]
        if use == "thrust_scale":
            return f"thrust_scale k {k:.3f} ({use})", thrust_scale_check(k)
        return f"k {k:.3f} ({use})", null_check(k)

    out = []
    for fit, hold in CRAZYFLIE_PAIRS:
        text, check = expectation(fit)
        held_k = truth[f"{hold}.csv"]["k"]
        out.append(FileSet(f"crazyflie {fit} -> {hold}", [logs[fit]], [logs[hold]],
                           f"{text}; held-out flight k {held_k:.3f}", check))
    for name, log in logs.items():
        first, second = split_halves(log)
        text, check = expectation(name)
        out.append(FileSet(f"crazyflie {name} 1st half -> 2nd half", [first], [second], text, check))
    return out


def ulog_logs(paths: list[Path], role: str, mass_kg: float) -> tuple[list[FlightLog], list]:
    return load_analysable(paths, role, mass_kg=mass_kg)


def sih_sets() -> list[FileSet]:
    folder = DATA / "px4-sih"
    truth = json.loads((folder / "truth.json").read_text())["files"]
    d = truth["circle_1_kdv0.3.ulg"]["expected_linear_drag_d_per_s"]
    tau = truth["circle_1_kdv0.3.ulg"]["extra_params"]["SIH_T_TAU"]
    expected = f"rotor_drag d = {d:g} 1/s (SIH_KDV / SIH_MASS); motor lag SIH_T_TAU {tau:g} s"
    sets = [("circles -> lemniscate", ["circle_1", "circle_2", "circle_3"], ["lemniscate_2.5"]),
            ("hover + steps -> circle 2 m/s", ["hover_0", "steps_0"], ["circle_2"])]
    out = []
    for name, fit, hold in sets:
        fit_logs, fit_skipped = ulog_logs([folder / f"{f}_kdv0.3.ulg" for f in fit], "fit", SIH_MASS_KG)
        hold_logs, hold_skipped = ulog_logs([folder / f"{f}_kdv0.3.ulg" for f in hold], "holdout", SIH_MASS_KG)
        out.append(FileSet(f"px4-sih {name} (raw ULogs, take-off and landing in)", fit_logs, hold_logs, expected,
                           drag_check(d), tuple(fit_skipped + hold_skipped)))
    return out


def sample_ulog_sets() -> list[FileSet]:
    out = []
    for path in sorted((DATA / "ulog").glob("*.ulg")):
        fit, fit_skipped = ulog_logs([path], "fit", SAMPLE_ULOG_MASS_KG)
        hold, hold_skipped = ulog_logs([path], "holdout", SAMPLE_ULOG_MASS_KG)
        out.append(FileSet(f"ulog {path.name} (itself)", fit, hold, "no truth: an answer, not a refusal", answered,
                           tuple(fit_skipped + hold_skipped)))
    return out


def run(file_set: FileSet) -> tuple[str, str, str]:
    """(selected with intervals and alternatives, held-out before -> after, verdict)."""
    try:
        result: Diagnosis = diagnose([[g] for g in file_set.fit], [[g] for g in file_set.holdout],
                                     unanalysed=file_set.unanalysed)
    except NoAnalysableFlightError as nothing:
        reasons = "; ".join(u.reason.split(": ", 1)[-1][:160] for u in nothing.unanalysed)
        return f"nothing to analyse ({reasons})", "-", "answered (no flight to analyse, not a refusal)"
    except FlightLogError as refusal:
        return f"REFUSED: {refusal}", "-", "NO: refused"
    doc = result.to_json()
    selected = "; ".join(
        f"{e['effect']} " + ", ".join(f"{k} {v:.3g} [{e['intervals'][k][0]:.3g}, {e['intervals'][k][1]:.3g}]"
                                      for k, v in e["params"].items())
        for e in doc["selected"]) or "none"
    alternatives = "; ".join(f"{a['effect']} ({', '.join(f'{k} {v:.3g}' for k, v in a['params'].items())}) "
                             f"instead of {a['instead_of']}" for a in doc["alternatives"])
    if alternatives:
        selected += f" | alternatives: {alternatives}"
    unobservable = [o["effect"] for o in doc["observability"] if o["status"] == "unobservable"]
    if unobservable:
        selected += f" | unobservable: {', '.join(unobservable)}"
    gap = doc["gap"]["holdout"]
    return selected, f"{gap['before']:.3f} -> {gap['after']:.3f}", file_set.check(doc)


def main() -> None:
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if not DATA.is_dir():
        raise SystemExit(f"no real data at {DATA} (the shared data folder beside the repository)")
    t0 = time.perf_counter()
    sets = [*crazyflie_sets(), *sih_sets(), *sample_ulog_sets()]
    for file_set in sets:
        selected, gap, verdict = run(file_set)
        print(f"\n{file_set.name}\n  selected: {selected}\n  held-out residual RMS [m/s^2]: {gap}\n"
              f"  expected: {file_set.expected}\n  meets it: {verdict}")
    print(f"\n{len(sets)} file sets in {time.perf_counter() - t0:.0f} s; "
          f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
