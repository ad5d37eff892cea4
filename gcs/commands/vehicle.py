"""`gcs vehicle`: the vehicle-modelling workflow (issue #8, docs/vehicle-modelling.md).

gcs vehicle from-bench BENCH.csv [--inertia Ixx,Iyy,Izz | --inertia-file PENDULUM.csv] [--mass kg]
    [--base configs/vehicles/X.yaml] [--current-limit A] --out configs/vehicles/NAME.yaml [--plot out.png]
gcs vehicle twin --vehicle base.yaml --gap gap.json --out twin.yaml
gcs vehicle report [--bench BENCH.csv] (--flights FIT.csv ... --holdout HOLD.csv ... | --session S.mcap)
    [--vehicle base.yaml] --out report.html
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gcs.identification.bench import DEFAULT_CURRENT_LIMIT_A, fit_bench
from gcs.identification.bench_data import read_bench_csv
from gcs.identification.pendulum import parse_inertia, read_pendulum_csv
from gcs.identification.vehicle_build import Geometry, build_vehicle, write_vehicle
from gcs.vehicle import load_vehicle


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="vehicle_command", required=True, metavar="ACTION")
    p = sub.add_parser("from-bench", help="fit rotor constants from thrust-stand data and write a vehicle config")
    p.add_argument("bench", type=Path, help="thrust-stand CSV (docs/vehicle-modelling.md)")
    inertia = p.add_mutually_exclusive_group()
    inertia.add_argument("--inertia", help="CAD principal moments Ixx,Iyy,Izz [kg m^2]")
    inertia.add_argument("--inertia-file", type=Path, help="bifilar-pendulum measurements CSV")
    p.add_argument("--mass", type=float, help="vehicle mass with battery [kg]")
    p.add_argument("--base", help="vehicle config (name or path) whose other values are kept")
    p.add_argument("--name", help="config name (default: the --out file name)")
    p.add_argument(
        "--current-limit",
        type=float,
        default=DEFAULT_CURRENT_LIMIT_A,
        help=f"continuous motor current limit [A] (default {DEFAULT_CURRENT_LIMIT_A:g})",
    )
    p.add_argument("--arm-length", type=float, help="without --base: centre to rotor axis [m]")
    p.add_argument("--rotor-radius", type=float, help="without --base: propeller radius [m]")
    p.add_argument("--layout", choices=("x", "plus"), default="x", help="without --base: rotor layout (default x)")
    p.add_argument("--out", type=Path, required=True, help="vehicle config YAML to write")
    p.add_argument("--plot", type=Path, help="PNG of the fits")
    p.set_defaults(_action=_from_bench)
    _add_later_actions(sub)


def _add_later_actions(sub: argparse._SubParsersAction) -> None:
    from gcs.commands import vehicle_twin

    vehicle_twin.add_actions(sub)


def run(args: argparse.Namespace) -> int:
    return int(args._action(args))


def _from_bench(args: argparse.Namespace) -> int:
    data = read_bench_csv(args.bench)
    fit = fit_bench(data, current_limit_a=args.current_limit)
    inertia = None
    inertia_lines: list[str] = []
    if args.inertia:
        inertia = parse_inertia(args.inertia)
        inertia_lines = ["inertia_kg_m2 from CAD (--inertia)"]
    elif args.inertia_file:
        estimate = read_pendulum_csv(args.inertia_file)
        inertia = estimate.inertia_kg_m2
        inertia_lines = [
            "inertia_kg_m2 from a bifilar pendulum (I = m g D^2 T^2 / (16 pi^2 L)): "
            + ", ".join(
                f"I{a}{a} = {v:.4g} ± {e:.2g}"
                for a, v, e in zip("xyz", inertia, estimate.standard_error_kg_m2, strict=True)
            )
        ]
    if args.mass is not None and not args.mass > 0:
        raise ValueError(f"--mass must be a positive number of kilograms, got {args.mass}")
    base = load_vehicle(args.base) if args.base else None
    name = args.name or args.out.stem
    vehicle = build_vehicle(
        fit,
        name=name,
        base=base,
        mass_kg=args.mass,
        inertia_kg_m2=inertia,
        geometry=Geometry(args.arm_length, args.rotor_radius, args.layout),
    )
    lines = fit.lines()
    comments = [
        f"{name}: written by `gcs vehicle from-bench {args.bench}`",
        "fit quality:",
        *(f"  {line}" for line in lines),
        *inertia_lines,
        f"fit details: {args.out.with_suffix('.fit.json').name}",
    ]
    write_vehicle(args.out, vehicle, comments)
    sidecar = args.out.with_suffix(".fit.json")
    summary = fit.summary()
    if inertia is not None:
        summary["inertia_kg_m2"] = list(inertia)
    sidecar.write_text(json.dumps(summary, indent=2) + "\n")
    for line in lines:
        print(line)
    if fit.current is not None and fit.current.extrapolated:
        print(f"warning: the {fit.current.limit_a:g} A limit lies beyond the measured speeds; sweep further")
    print(f"wrote {args.out} (loads as a vehicle config) and {sidecar}")
    if args.plot:
        from gcs.identification.bench_plot import save_bench_plot

        save_bench_plot(args.plot, data, fit)
        print(f"wrote {args.plot}")
    return 0
