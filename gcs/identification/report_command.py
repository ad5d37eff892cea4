"""`gcs vehicle report`: bench constants, effects found and the gap before/after on held-out flights, as one HTML.

Held-out gap: each held-out log's references are re-flown closed loop by the nominal model and
by the twin (`gcs.identification.replay`), and each trajectory is compared with the logged one
(RMS distance [m]). With `--session`, every agent of the recording is exported
(`gcs.recording.export`), and each log is split in time: the first SESSION_FIT_FRACTION fits,
the rest is held out.
"""

from __future__ import annotations

import argparse
import base64
import html
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from gcs.flightlog import FlightLog
from gcs.identification.replay import replay, replay_errors
from gcs.identification.twin import make_twin
from gcs.sim2real.diagnose import diagnose
from gcs.sim2real.inputs import group_flights, load_flight_logs
from gcs.vehicle import load_vehicle

SESSION_FIT_FRACTION = 0.6
"""Share of each session log (from its start) used for fitting; the rest is held out."""


def _png(fig: plt.Figure) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return f'<img src="data:image/png;base64,{base64.b64encode(buffer.getvalue()).decode("ascii")}">'


def _split(log: FlightLog, fraction: float) -> tuple[FlightLog, FlightLog]:
    cut = int(len(log) * fraction)

    def part(s: slice, label: str) -> FlightLog:
        def take(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[s]

        meta = {**log.meta, "flight": f"{log.meta.get('flight', log.source)}-{label}"}
        return FlightLog(log.t[s], log.position[s], log.quaternion[s], log.thrust[s], take(log.velocity),
                         take(log.body_rates), take(log.reference), meta, f"{log.source}[{label}]")

    return part(slice(0, cut), "fit"), part(slice(cut, None), "holdout")


def _session_logs(path: Path) -> tuple[list[FlightLog], list[FlightLog]]:
    from gcs.recording.export import export_agent
    from gcs.recording.reader import read_session

    session = read_session(path)
    fit, hold = [], []
    for agent_id in session.agents():
        first, second = _split(export_agent(session, agent_id), SESSION_FIT_FRACTION)
        fit.append(first)
        hold.append(second)
    if not fit:
        raise ValueError(f"{path}: the session has no agents")
    return fit, hold


def run_report(args: argparse.Namespace) -> int:
    sections: list[str] = []
    vehicle = load_vehicle(args.vehicle)
    if args.bench:
        sections.append(_bench_section(args.bench, args.current_limit))
    if args.session:
        fit_logs, hold_logs = _session_logs(args.session)
    elif args.flights and args.holdout:
        fit_logs, hold_logs = load_flight_logs(args.flights), load_flight_logs(args.holdout)
    elif args.flights or args.holdout:
        raise ValueError("give both --flights (to fit) and --holdout (to score), or --session")
    else:
        fit_logs, hold_logs = [], []
    if fit_logs:
        sections.append(_flight_section(vehicle, fit_logs, hold_logs))
    if not sections:
        raise ValueError("nothing to report: give --bench and/or flights (--flights/--holdout or --session)")
    title = f"Vehicle model report: {html.escape(vehicle.name)}"
    document = (f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title><style>"
                "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
                "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}</style></head><body>"
                f"<h1>{title}</h1>{''.join(sections)}</body></html>")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(document)
    print(f"wrote {args.out}")
    return 0


def _bench_section(path: Path, current_limit_a: float) -> str:
    from gcs.identification.bench import fit_bench
    from gcs.identification.bench_data import read_bench_csv
    from gcs.identification.bench_plot import bench_figure

    data = read_bench_csv(path)
    fit = fit_bench(data, current_limit_a=current_limit_a)
    items = "".join(f"<li>{html.escape(line)}</li>" for line in fit.lines())
    return (f"<h2>Bench: {html.escape(path.name)}</h2><p>Fitted constants (± one standard error):</p><ul>{items}</ul>"
            + _png(bench_figure(data, fit)))


def _flight_section(vehicle, fit_logs: list[FlightLog], hold_logs: list[FlightLog]) -> str:
    result = diagnose(group_flights(fit_logs), group_flights(hold_logs), vehicle=vehicle)
    document = result.to_json()
    twin = make_twin(vehicle, result.effects_config())
    flown = replay(hold_logs, [vehicle, twin], vehicle)
    errors = replay_errors(hold_logs, flown)
    rows = "".join(
        f"<tr><td style='text-align:left'>{html.escape(Path(log.source).name)}</td><td>{1e3 * errors[0, k]:.1f}</td>"
        f"<td>{1e3 * errors[1, k]:.1f}</td><td>{errors[1, k] / max(errors[0, k], 1e-12):.2f}</td></tr>"
        for k, log in enumerate(hold_logs)
    )
    effects = "".join(
        f"<li><b>{html.escape(e['effect'])}</b>: "
        + ", ".join(f"{html.escape(k)} = {v:.4g}" for k, v in e["params"].items()) + "</li>"
        for e in document["selected"]
    ) or "<li>none</li>"
    gap = document["gap"]["holdout"]
    nominal_rms = float(np.sqrt(np.mean(errors[0] ** 2)))
    twin_rms = float(np.sqrt(np.mean(errors[1] ** 2)))
    return (
        f"<h2>Effects found by the gap tool</h2><p>{html.escape(result.conclusion())}</p><ul>{effects}</ul>"
        f"<p>Held-out acceleration residual RMS {gap['before']:.3f} → {gap['after']:.3f} m/s² "
        f"(noise floor {document['gap']['noise_floor']:.3f}).</p>"
        "<h2>Gap on held-out flights: nominal vs twin</h2>"
        "<p>Each held-out flight's logged references re-flown closed loop (RPT, nominal gains) by the nominal model "
        "and by the twin; RMS distance to the logged trajectory.</p>"
        f"<table><tr><th>flight</th><th>nominal [mm]</th><th>twin [mm]</th><th>twin / nominal</th></tr>{rows}"
        f"<tr><th style='text-align:left'>all</th><th>{1e3 * nominal_rms:.1f}</th><th>{1e3 * twin_rms:.1f}</th>"
        f"<th>{twin_rms / max(nominal_rms, 1e-12):.2f}</th></tr></table>"
        + _png(_trajectory_figure(hold_logs, flown))
    )


def _trajectory_figure(logs: list[FlightLog], flown: np.ndarray) -> plt.Figure:
    shown = min(len(logs), 3)
    fig, axes = plt.subplots(1, shown, figsize=(5 * shown, 4), squeeze=False)
    for k in range(shown):
        ax = axes[0, k]
        log = logs[k]
        ax.plot(log.position[:, 0], log.position[:, 1], "k-", lw=1.5, label="logged")
        for m, label in ((0, "nominal"), (1, "twin")):
            ax.plot(flown[m, k, :, 0], flown[m, k, :, 1], "--", lw=1, label=label)
        ax.set(title=Path(log.source).name, xlabel="x [m]", ylabel="y [m]", aspect="equal")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
