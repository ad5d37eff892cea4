"""Setpoint stream to 50 emulated PX4 vehicles at 50 Hz from one GCS process: rate, jitter, CPU.

The emulator runs in a child process (its own CPU), the link in this one. Prints per-vehicle
receive rates (counted by the emulator), the p50/p99 interval jitter between consecutive
sends, and the CPU the GCS process used. Target: every vehicle >= 49 Hz, p99 jitter <= 5 ms.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import resource
import sys
import time

import numpy as np

VEHICLES = 50
RATE_HZ = 50.0
MEASURE_S = 10.0
TARGET_RATE_HZ = 49.0
TARGET_P99_JITTER_MS = 5.0


def run_emulator(port: int, ready: mp.Queue, done: mp.Queue) -> None:
    from gcs.px4_emulator.emulator import EmulatorConfig, VehicleEmulator

    config = EmulatorConfig(
        count=VEHICLES, base_port=port, shared_port=True, physics_rate_hz=250.0, control_rate_hz=50.0,
        telemetry_scale=0.2, vehicle="nuswarm", apply_effects=False,
    )  # fmt: skip
    with VehicleEmulator(config) as emulator:
        ready.put(True)
        window = done.get()
        counts_start = [b.setpoints_received for b in emulator.behaviours]
        time.sleep(window)
        counts_end = [b.setpoints_received for b in emulator.behaviours]
        done.put([(e - s) / window for s, e in zip(counts_start, counts_end, strict=True)])
        done.get()


def main() -> int:
    from gcs.mavlink_link.link import LinkConfig, MavlinkLink

    realtime = "--realtime" in sys.argv
    if realtime:  # the reader threads too: a reader preempted while holding the GIL would stall the scheduler
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        except OSError:
            print("SCHED_FIFO refused; running at normal priority")
    config = LinkConfig(connections=["udpin:127.0.0.1:0"], setpoint_rate_hz=RATE_HZ, realtime_priority=realtime)
    link = MavlinkLink(config)
    port = link.connections[0].local_port
    assert port is not None
    link.start()
    ctx = mp.get_context("spawn")
    ready: mp.Queue = ctx.Queue()
    done: mp.Queue = ctx.Queue()
    child = ctx.Process(target=run_emulator, args=(port, ready, done), daemon=True)
    child.start()
    ready.get(timeout=30)
    ids = list(range(1, VEHICLES + 1))
    if not link.wait_for_vehicles(ids, 10.0):
        print("vehicles did not all appear", file=sys.stderr)
        return 1
    for s in ids:
        link.set_position_target(s, np.array([0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), 0.0)
    time.sleep(1.0)
    link.send_times_s.clear()
    link.record_send_times = True
    cpu_start = resource.getrusage(resource.RUSAGE_SELF)
    wall_start = time.monotonic()
    done.put(MEASURE_S)
    rates = done.get(timeout=MEASURE_S + 30)
    wall = time.monotonic() - wall_start
    cpu_end = resource.getrusage(resource.RUSAGE_SELF)
    link.record_send_times = False
    done.put(True)
    cpu_s = (cpu_end.ru_utime - cpu_start.ru_utime) + (cpu_end.ru_stime - cpu_start.ru_stime)
    jitter_ms = np.concatenate(
        [np.abs(np.diff(np.array(t)) - 1.0 / RATE_HZ) * 1000.0 for t in link.send_times_s.values() if len(t) > 2]
    )
    send_rates = [len(t) / wall for t in link.send_times_s.values()]
    link.close()
    child.join(timeout=10)
    p50, p99 = np.percentile(jitter_ms, [50, 99])
    print(f"MAVLink setpoint stream: {VEHICLES} vehicles x {RATE_HZ:.0f} Hz for {MEASURE_S:.0f} s (one GCS process)")
    print(f"  scheduler priority: {'SCHED_FIFO' if realtime else 'normal'}; load average {os.getloadavg()[0]:.2f}")
    print(f"  received per vehicle [Hz]: min {min(rates):.2f}  mean {np.mean(rates):.2f}  max {max(rates):.2f}")
    print(f"  sent per vehicle [Hz]:     min {min(send_rates):.2f}  mean {np.mean(send_rates):.2f}")
    print(f"  send interval jitter [ms]: p50 {p50:.3f}  p99 {p99:.3f}  max {jitter_ms.max():.3f}")
    print(f"  GCS CPU: {cpu_s:.2f} s in {wall:.1f} s wall = {100 * cpu_s / wall:.1f} % of one core")
    ok = min(rates) >= TARGET_RATE_HZ and p99 <= TARGET_P99_JITTER_MS
    print(f"  target (>= {TARGET_RATE_HZ} Hz each, p99 <= {TARGET_P99_JITTER_MS} ms): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
