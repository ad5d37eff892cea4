"""Runtime of `gap diagnose` on 10 minutes of 100 Hz flight log (target <= 10 s).

Ten 60 s flights from our Simulator (rotor drag and latency switched on), five to fit and five
held out: 60,000 samples in all. Reports the time of the diagnosis alone (the flights are
generated first, and CSV parsing is timed separately).

    .venv/bin/python benchmarks/gap.py
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs.flightlog import read_flight_log, write_flight_log
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.synthetic import FlightJob, effects_config, fly
from gcs.vehicle import load_vehicle

TARGET_S = 10.0


def main() -> None:
    vehicle = load_vehicle("nuswarm")
    effects = effects_config({"rotor_drag": {"dx": 0.35, "dy": 0.35, "dz": 0.0}, "latency": {"delay": 0.04}})
    patterns = ["steps", "circle_medium", "ground", "lemniscate", "hover"] * 2
    t0 = time.perf_counter()
    logs = fly(vehicle, [FlightJob(p, effects, f"f{i}") for i, p in enumerate(patterns)],
               rng=np.random.default_rng(0), duration_s=60.0)
    print(f"flew {len(logs)} x 60 s in {time.perf_counter() - t0:.0f} s")
    with tempfile.TemporaryDirectory() as folder:
        paths = [write_flight_log(Path(folder) / f"f{i}.csv", g[0]) for i, g in enumerate(logs)]
        t0 = time.perf_counter()
        loaded = [[read_flight_log(p)] for p in paths]
        read_s = time.perf_counter() - t0
    samples = sum(len(g[0]) for g in loaded)
    t0 = time.perf_counter()
    result = diagnose(loaded[:5], loaded[5:], vehicle=vehicle)
    elapsed = time.perf_counter() - t0
    load = os.getloadavg()[0]
    cores = os.cpu_count() or 1
    print(f"{samples} samples ({samples / 100 / 60:.1f} min at 100 Hz): CSV read {read_s:.2f} s, "
          f"diagnosis {elapsed:.2f} s (target <= {TARGET_S:.0f} s; load average {load:.2f} on {cores} cores) "
          f"-> {result.conclusion()}")
    if elapsed > TARGET_S:
        if load < cores:
            raise SystemExit(f"too slow: {elapsed:.1f} s > {TARGET_S} s on an idle machine")
        print(f"over the target on a busy machine (load {load:.2f} on {cores} cores): not judged")


if __name__ == "__main__":
    main()
