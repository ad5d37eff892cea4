"""Matched filtering, noise estimation and the timing filters of the gap tool."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.sim2real.signals import (
    correlate_at,
    derivative_filter,
    first_order_lag,
    fractional_delay,
    long_run_variance,
    position_noise_std,
)

pytestmark = pytest.mark.unit


def test_matched_kernel_makes_sg_second_derivative_equal_filtered_acceleration():
    dt = 0.01
    f = derivative_filter(0.25, dt)
    t = np.arange(3000) * dt
    p = np.sin(2 * t) + 0.3 * np.sin(7 * t) + t**2
    a = -4 * np.sin(2 * t) - 0.3 * 49 * np.sin(7 * t) + 2
    index = np.arange(f.half, t.size - f.half, 5)
    matched = correlate_at(a, f.matched_second, index)
    direct = correlate_at(p, f.second, index)
    assert np.max(np.abs(direct - matched)) < 1e-3 * np.max(np.abs(a))
    # Without the matched kernel the smoothing bias is large: that is what the kernel is for.
    assert np.max(np.abs(direct - a[index])) > 0.3
    assert f.matched_second.sum() == pytest.approx(1.0)


def test_noise_estimate_recovers_white_noise(rng):
    t = np.arange(5000) * 0.01
    p = np.stack([np.sin(t), np.cos(0.5 * t), 0.1 * t], axis=1)
    assert position_noise_std(p + rng.normal(0, 1e-3, p.shape)) == pytest.approx(1e-3, rel=0.1)


def test_fractional_delay_and_lag():
    x = np.linspace(0, 1, 101)
    assert np.allclose(fractional_delay(x, 2.5)[10:], x[10:] - 0.025)
    ramp = 0.5 * np.arange(400) * 0.01
    lagged = first_order_lag(ramp, 5.0)  # tau = 0.05 s at 100 Hz: steady lag 0.025
    assert lagged[-1] == pytest.approx(ramp[-1] - 0.025, abs=1e-9)
    assert np.array_equal(first_order_lag(ramp, 0.0), ramp)


def test_long_run_variance_of_white_noise_is_its_variance(rng):
    x = rng.normal(0, 2.0, 20000)
    assert long_run_variance(x, 20) == pytest.approx(4.0, rel=0.1)
