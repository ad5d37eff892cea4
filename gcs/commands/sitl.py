"""`gcs sitl`: PX4-compatible emulated vehicles on UDP, like PX4 SITL (vehicle i -> GCS port base + i)."""

from __future__ import annotations

import argparse
import time

from gcs.px4_emulator.emulator import EmulatorConfig, VehicleEmulator

_STATUS_PERIOD_S = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--count", type=int, default=1, help="number of vehicles (system ids 1..count)")
    parser.add_argument("--base-port", type=int, default=14540, help="vehicle i sends to GCS port base + i")
    parser.add_argument("--shared-port", action="store_true", help="all vehicles send to the base port")
    parser.add_argument("--gcs-host", default="127.0.0.1")
    parser.add_argument("--local-base-port", type=int, default=14580, help="vehicle i binds this + i (0: any)")
    parser.add_argument(
        "--vehicle", default="nuswarm_physical", help="vehicle config (default: the emulated physical NUSwarm twin)"
    )
    parser.add_argument("--nominal", action="store_true", help="switch the vehicle's unmodelled effects off")
    parser.add_argument("--latency", type=float, default=0.0, help="injected one-way link latency [s]")
    parser.add_argument("--loss", type=float, default=0.0, help="injected packet loss probability [0, 1]")
    parser.add_argument("--signing-key", help="64 hex digits: MAVLink 2 signing secret")
    parser.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: run until ^C)")
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="PX4 parameter, e.g. COM_OF_LOSS_T=0.5"
    )


def run(args: argparse.Namespace) -> int:
    params: dict[str, float] = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--param {item!r}: expected NAME=VALUE")
        params[name.strip().upper()] = float(value)
    config = EmulatorConfig(
        count=args.count,
        base_port=args.base_port,
        shared_port=args.shared_port,
        gcs_host=args.gcs_host,
        local_base_port=args.local_base_port,
        vehicle=args.vehicle,
        apply_effects=not args.nominal,
        latency_s=args.latency,
        loss_probability=args.loss,
        params=params,
        signing_key_hex=args.signing_key,
    )
    emulator = VehicleEmulator(config)
    effects = ", ".join(emulator.vehicle.effects.active()) if config.apply_effects else "none"
    ports = emulator.local_ports
    print(f"gcs sitl: {config.count} x {emulator.vehicle.name} (effects: {effects})")
    for i, port in enumerate(ports):
        target = config.base_port + (0 if config.shared_port else i)
        print(f"  system id {config.system_id_base + i}: udp {config.bind_host}:{port} -> {config.gcs_host}:{target}")
    emulator.start()
    started = time.monotonic()
    try:
        while args.duration <= 0.0 or time.monotonic() - started < args.duration:
            time.sleep(min(_STATUS_PERIOD_S, max(args.duration - (time.monotonic() - started), 0.05))
                       if args.duration > 0 else _STATUS_PERIOD_S)  # fmt: skip
    except KeyboardInterrupt:
        pass
    finally:
        emulator.close()
    return 0
