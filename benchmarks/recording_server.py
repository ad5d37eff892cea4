"""Recording overhead inside the operator server: 100 agents hovering, recording off vs on.

Prints, for each case, the process CPU share (% of one core), the control loop's busy
fraction and lateness p99, and with recording the file size per minute. Run:
`.venv/bin/python benchmarks/recording_server.py [--agents 100] [--seconds 20]`.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import httpx

from gcs.runtime.settings import RecordingConfig, ServerSettings, SwarmGroupConfig
from gcs.server import BackgroundServer

TOKEN = "bench"


def measure(agents: int, seconds: float, record: Path | None) -> dict[str, float]:
    settings = ServerSettings(
        rest_port=0, ui=False, token=TOKEN, planner="direct", world="empty",
        swarm=[SwarmGroupConfig(count=agents)],
        recording=RecordingConfig(enabled=record is not None, path=str(record) if record else None),
    )
    with BackgroundServer(settings, timeout_s=60) as server:
        headers = {"Authorization": f"Bearer {TOKEN}"}
        with httpx.Client(base_url=server.rest_url, headers=headers, timeout=30) as http:
            http.post("/api/swarm/arm").raise_for_status()
            http.post("/api/swarm/takeoff").raise_for_status()
            time.sleep(3.0)  # airborne, then measure
            http.get("/api/health")  # starts a CPU window
            cpu_start, wall_start = time.process_time(), time.monotonic()
            time.sleep(seconds)
            cpu = 100.0 * (time.process_time() - cpu_start) / (time.monotonic() - wall_start)
            health = http.get("/api/health").json()
    control = next(loop for loop in health["loops"] if loop["name"] == "control")
    result = {"cpu_percent": cpu, "control_busy_percent": 100 * control["busy_fraction"],
              "control_late_p99_ms": control["late_p99_ms"], "control_overruns": control["overruns"]}
    if record is not None:
        result["mb_per_minute"] = record.stat().st_size / 1e6 / (health["station_time_s"] / 60.0)
        result["dropped"] = health["recording"]["dropped"]
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--agents", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        off = measure(args.agents, args.seconds, None)
        on = measure(args.agents, args.seconds, Path(folder) / "bench.mcap")
    print(f"{args.agents} agents hovering, states recorded at 100 Hz, references/setpoints at 50 Hz")
    print(f"{'':<24}{'recording off':>16}{'recording on':>16}")
    for key in off:
        print(f"{key:<24}{off[key]:>16.2f}{on[key]:>16.2f}")
    for key in ("mb_per_minute", "dropped"):
        print(f"{key:<24}{'':>16}{on[key]:>16.2f}")
    print(f"recording overhead: {on['cpu_percent'] - off['cpu_percent']:+.1f} % of one core")


if __name__ == "__main__":
    main()
