"""HTML report of a diagnosis: matplotlib figures embedded as base64 PNG (the file edge)."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from gcs.sim2real.diagnose import Diagnosis
from gcs.sim2real.effects import model_acceleration
from gcs.sim2real.localize import features
from gcs.sim2real.predict import prediction_errors


def _png(fig: plt.Figure) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _residual_plots(result: Diagnosis) -> str:
    flights = result.holdout_flights
    feats = features(flights)
    before = np.linalg.norm(np.concatenate(result.holdout_before), axis=1)
    after = np.linalg.norm(np.concatenate(result.holdout_after), axis=1)
    time = np.concatenate([f.t[f.index] for f in flights])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, values, label in zip(axes, (feats.speed, feats.height, time), ("speed [m/s]", "height [m]", "time [s]"),
                                 strict=True):
        ax.scatter(values, before, s=3, alpha=0.4, label="nominal")
        ax.scatter(values, after, s=3, alpha=0.4, label="with selected effects")
        ax.axhline(result.noise_floor_m_s2, color="k", lw=0.8, ls="--", label="noise floor")
        ax.set_xlabel(label)
        ax.set_ylabel("|residual| [m/s^2]")
        ax.legend(fontsize=7)
    fig.suptitle("Held-out residual (filtered acceleration, measured - model)")
    return _png(fig)


def _score_plot(result: Diagnosis) -> str:
    alone = sorted(result.selection.alone, key=lambda c: -c.holdout_improvement)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    colours = ["tab:green" if c.significant else "tab:gray" for c in alone]
    ax.bar([c.effect for c in alone], [c.holdout_improvement for c in alone], color=colours)
    ax.set_ylabel("held-out MSE reduction (alone)")
    ax.tick_params(axis="x", rotation=45)
    ax.set_title("Per-effect held-out score (green: significant)")
    return _png(fig)


def _prediction_plot(result: Diagnosis) -> str:
    flight = result.holdout_flights[0]
    nominal, final = result.selection.nominal.params, result.selection.final.params
    fig, axes = plt.subplots(1, 2, figsize=(14, 4))
    i = flight.index
    for axis, name in enumerate("xyz"):
        axes[0].plot(flight.t[i], flight.measured[:, axis], lw=1, label=f"measured a{name}")
        axes[0].plot(flight.t[i], flight.filtered(model_acceleration(flight, final))[:, axis], lw=0.8, ls="--",
                     label=f"model a{name}")
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("filtered acceleration [m/s^2]")
    axes[0].legend(fontsize=7, ncol=2)
    for params, label in ((nominal, "nominal"), (final, "with effects")):
        errors = prediction_errors(flight, params, 1.0)
        axes[1].plot(errors, lw=0.8, label=label)
    axes[1].set_xlabel("start index (every 0.1 s)")
    axes[1].set_ylabel("open-loop position error at 1 s [m]")
    axes[1].legend()
    fig.suptitle(f"Predicted vs measured: {flight.name}")
    return _png(fig)


def _with_intervals(params: dict[str, float], intervals: dict[str, list[float]]) -> str:
    """'k=1.42 [1.38, 1.46], ...' (HTML-escaped)."""
    parts = []
    for key, value in params.items():
        low_high = intervals.get(key)
        span = f" [{low_high[0]:.4g}, {low_high[1]:.4g}]" if low_high else ""
        parts.append(f"{key}={value:.4g}{span}")
    return html.escape(", ".join(parts))


def _selected_section(doc: dict[str, Any]) -> str:
    rows = "".join(
        f"<tr><td>{html.escape(e['effect'])}</td><td>{_with_intervals(e['params'], e['intervals'])}</td></tr>"
        for e in doc["selected"]
    )
    alternatives = "".join(
        f"<tr><td>{html.escape(a['effect'])}</td><td>{html.escape(a['instead_of'])}</td>"
        f"<td>{_with_intervals(a['params'], a['intervals'])}</td><td>{a['holdout_improvement']:.3f}</td>"
        f"<td>{html.escape(a['separating_manoeuvre'])}</td></tr>"
        for a in doc["alternatives"]
    )
    table = (f"<table border=1><tr><th>effect</th><th>parameters [{html.escape(doc['interval_method'])}]</th></tr>"
             f"{rows}</table>") if rows else "<p>No effect selected.</p>"
    if alternatives:
        table += ("<h3>Alternatives: effects the held-out flights cannot tell from the selected ones</h3>"
                  "<table border=1><tr><th>effect</th><th>instead of</th><th>parameters</th>"
                  f"<th>held-out improvement</th><th>manoeuvre that separates them</th></tr>{alternatives}</table>")
    return table


def _observability_section(doc: dict[str, Any]) -> str:
    rows = "".join(
        f"<tr><td>{html.escape(o['effect'])}</td><td>{html.escape(o['status'])}</td>"
        f"<td>{html.escape(', '.join(f'{k}={v:.3g}' for k, v in (o.get('min_detectable') or {}).items()))}</td>"
        f"<td>{html.escape(', '.join(f'{k}={v:.3g}' for k, v in o['reference'].items()))}</td>"
        f"<td>{html.escape(o['statement'])}</td></tr>"
        for o in doc["observability"]
    )
    return ("<h2>Could these flights show it?</h2><table border=1><tr><th>effect</th><th>status</th>"
            f"<th>smallest detectable</th><th>size that matters</th><th></th></tr>{rows}</table>")


def _files_section(doc: dict[str, Any]) -> str:
    items = []
    for record in doc["files"]:
        left_out = "".join(f"<li>{html.escape(e['rule'])}: {e['seconds']:.2f} s ({html.escape(e['reason'])})</li>"
                           for e in record["exclusions"])
        warnings = "".join(f"<li>warning: {html.escape(w)}</li>" for w in record["warnings"])
        items.append(f"<li>{html.escape(record['role'])} {html.escape(record['source'])}: "
                     f"{record['analysed_s']:.1f} of {record['duration_s']:.1f} s analysed"
                     f"<ul>{left_out}{warnings}</ul></li>")
    return f"<h2>Files: what was left out and why</h2><ul>{''.join(items)}</ul>"


def write_report(path: Path, result: Diagnosis) -> Path:
    """Write the HTML report of `result` to `path`."""
    doc = result.to_json()
    rows = "".join(
        f"<tr><td>{html.escape(c['effect'])}</td><td>{c['holdout_improvement']:.3f}</td>"
        f"<td>{c['f_test_p']:.2g}</td><td>{c['holdout_test_p']:.2g}</td><td>{c['significant']}</td>"
        f"<td>{_with_intervals(c['params'], c['intervals'])}</td></tr>"
        for c in doc["candidates"]
    )
    where = "".join(f"<li>{html.escape(e['statement'])} (score {e['score']:.2f})</li>" for e in doc["localization"])
    gap = doc["gap"]
    prediction = "".join(
        f"<li>{h}: {v['before']:.4f} m -> {v['after']:.4f} m</li>" for h, v in doc["prediction"].items()
    )
    body = f"""<!doctype html><html><head><meta charset="utf-8"><title>gap diagnosis</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}} td,th{{padding:2px 8px}}</style></head><body>
<h1>Sim-to-real gap diagnosis</h1><p><b>{html.escape(result.conclusion())}</b></p>
<h2>Selected effects</h2>{_selected_section(doc)}
<h2>How far it shrinks</h2><p>Residual RMS [m/s^2]: fit {gap['fit']['before']:.4f} -> {gap['fit']['after']:.4f};
held-out {gap['holdout']['before']:.4f} -> {gap['holdout']['after']:.4f}; noise floor {gap['noise_floor']:.4f}.</p>
<ul>{prediction}</ul>
<h2>Where</h2><ol>{where}</ol><img src="data:image/png;base64,{_residual_plots(result)}">
<h2>Which effect</h2><table border=1><tr><th>effect</th><th>held-out improvement</th><th>F-test p</th>
<th>held-out test p</th><th>significant</th><th>params</th></tr>{rows}</table>
<img src="data:image/png;base64,{_score_plot(result)}">
{_observability_section(doc)}
<h2>Predicted vs measured</h2><img src="data:image/png;base64,{_prediction_plot(result)}">
{_files_section(doc)}
{_unanalysed_section(doc["unanalysed"])}
</body></html>"""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(body)
    return path


def _unanalysed_section(entries: list[dict[str, str]]) -> str:
    if not entries:
        return ""
    items = "".join(f"<li>{html.escape(e['role'])}: {html.escape(e['reason'])}</li>" for e in entries)
    return f"<h2>Not analysed</h2><ul>{items}</ul>"


def write_empty_report(path: Path, document: dict[str, Any]) -> Path:
    """The report when no log held an analysable flight: the conclusion and each log's reason."""
    body = f"""<!doctype html><html><head><meta charset="utf-8"><title>gap diagnosis</title></head>
<body style="font-family:sans-serif;max-width:1100px;margin:auto"><h1>Sim-to-real gap diagnosis</h1>
<p><b>{html.escape(document["conclusion"])}</b></p>{_unanalysed_section(document["unanalysed"])}</body></html>"""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(body)
    return path
