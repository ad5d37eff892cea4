"""Plots of the bench fits (matplotlib, Agg): thrust vs speed, torque vs thrust, current, step responses."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from gcs.identification.bench import BenchFit
from gcs.identification.bench_data import BenchData

_MAX_SCATTER_POINTS = 3000
_STEPS_SHOWN = 4


def bench_figure(data: BenchData, fit: BenchFit) -> plt.Figure:
    """A 2 x 2 figure of the data with the fitted curves."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    stride = max(1, len(data) // _MAX_SCATTER_POINTS)
    speed, thrust, torque = data.speed_rad_s[::stride], data.thrust_n[::stride], data.torque_n_m[::stride]
    grid = np.linspace(0.0, max(float(np.max(data.speed_rad_s)), fit.current.max_speed_rad_s if fit.current else 0.0))
    ax = axes[0, 0]
    ax.plot(speed, thrust, ".", ms=2, alpha=0.4, label="measured")
    kt = fit.motor_constant
    ax.plot(grid, kt.value * grid**2, "r-", label=f"k_t = {kt.value:.4g} (R² {kt.r_squared:.4f})")
    ax.set(xlabel="rotor speed [rad/s]", ylabel="thrust [N]", title="T = k_t ω²")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    km = fit.moment_constant
    ax.plot(thrust, torque * 1e3, ".", ms=2, alpha=0.4, label="measured")
    line = np.linspace(0.0, float(np.max(data.thrust_n)))
    ax.plot(line, km.value * line * 1e3, "r-", label=f"k_m = {km.value:.4g} m (R² {km.r_squared:.4f})")
    ax.set(xlabel="thrust [N]", ylabel="|torque| [mN m]", title="Q = k_m T")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    if fit.current is not None and data.current_a is not None:
        c = fit.current
        ax.plot(speed, data.current_a[::stride], ".", ms=2, alpha=0.4, label="measured")
        ax.plot(grid, c.current(grid), "r-", label=f"I = {c.a:.2g} + {c.b:.3g} (ω/ω_ref)^{c.p:.2f}")
        ax.axhline(c.limit_a, color="k", ls="--", lw=0.8)
        limit_label = f"{c.max_speed_rad_s:.0f} rad/s at {c.limit_a:g} A"
        ax.axvline(c.max_speed_rad_s, color="k", ls=":", lw=0.8, label=limit_label)
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no current column", ha="center", va="center", transform=ax.transAxes)
    ax.set(xlabel="rotor speed [rad/s]", ylabel="current [A]", title="current and the speed limit")
    ax = axes[1, 1]
    if fit.steps is not None and data.time_s is not None:
        shown = _representative_steps(fit)
        for response in shown:
            window = (data.time_s >= response.start_s) & (data.time_s < response.start_s + 6 * response.tau_s)
            t = data.time_s[window] - response.start_s
            ax.plot(t * 1e3, data.speed_rad_s[window], ".", ms=2, alpha=0.5)
            model = response.final + (response.initial - response.final) * np.exp(-t / response.tau_s)
            label = f"{'up' if response.rising else 'down'} τ={1e3 * response.tau_s:.1f} ms"
            ax.plot(t * 1e3, model, "-", lw=1, label=label)
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no step test (time column)", ha="center", va="center", transform=ax.transAxes)
    ax.set(xlabel="time after step [ms]", ylabel="rotor speed [rad/s]", title="first-order step responses")
    fig.suptitle(f"bench fit: {Path(fit.source).name}")
    fig.tight_layout()
    return fig


def _representative_steps(fit: BenchFit) -> list:
    assert fit.steps is not None
    rising = [r for r in fit.steps.steps if r.rising][: _STEPS_SHOWN // 2]
    falling = [r for r in fit.steps.steps if not r.rising][: _STEPS_SHOWN // 2]
    return rising + falling


def save_bench_plot(path: str | Path, data: BenchData, fit: BenchFit) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = bench_figure(data, fit)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bench_png(data: BenchData, fit: BenchFit) -> bytes:
    """The figure as PNG bytes (for the HTML report)."""
    fig = bench_figure(data, fit)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    plt.close(fig)
    return buffer.getvalue()
