"""Signal processing for the gap tool: Savitzky-Golay derivatives, matched filtering, noise and HAC statistics.

Accelerations are taken from noisy mocap positions by a Savitzky-Golay (local cubic) second
derivative. Its smoothing would bias any comparison with an unsmoothed model, so every model
signal is passed through the *matched* kernel: the smoothing kernel K for which
SG2(p) = K * p'' holds exactly for the sampled signal (K is the double cumulative sum of the
SG coefficients, Savitzky & Golay 1964; the [1/6, 2/3, 1/6] factor is the exact integral of a
piecewise-linear acceleration over one second difference). Measured and predicted
accelerations then carry identical filtering and the residual is unbiased whatever the
trajectory. Shapes: signals (T, ...) with time first; a filtered signal is evaluated only at
chosen sample indices (decimation), which keeps the fit fast for long logs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs

_SG_ORDER = 3
_NOISE_WINDOW = 7


@dataclass(frozen=True)
class DerivativeFilter:
    """Savitzky-Golay differentiators and the matched kernels of one window, for sample period dt.

    Attributes:
        window: odd number of samples W.
        dt: sample period [s].
        smooth, first, second: SG coefficients (W,) for value, d/dt [1/s], d2/dt2 [1/s^2] in
            correlation order (output at index n uses samples n - W//2 .. n + W//2).
        matched_second: kernel (W,) with sum 1 such that correlate(second, p) equals
            correlate(matched_second, p'') for the sampled acceleration p''.
        matched_first: kernel (W,) with sum 1 such that correlate(first, p) = correlate(matched_first, p').
    """

    window: int
    dt: float
    smooth: np.ndarray
    first: np.ndarray
    second: np.ndarray
    matched_second: np.ndarray
    matched_first: np.ndarray

    @property
    def half(self) -> int:
        return self.window // 2


def derivative_filter(window_s: float, dt: float) -> DerivativeFilter:
    """Build the SG filters for a window of about `window_s` seconds at sample period `dt` [s]."""
    window = max(round(window_s / dt) | 1, 2 * _SG_ORDER + 1)
    # savgol 'dot' coefficients are in correlation order (first coefficient multiplies the oldest sample).
    smooth = savgol_coeffs(window, _SG_ORDER, deriv=0, delta=dt, use="dot")
    first = savgol_coeffs(window, _SG_ORDER, deriv=1, delta=dt, use="dot")
    second = savgol_coeffs(window, _SG_ORDER, deriv=2, delta=dt, use="dot")
    # second = K2 (*) [1, -2, 1] / dt^2 in correlation order; K2 has W - 2 taps.
    k2 = np.cumsum(np.cumsum(second))[: window - 2] * dt * dt
    matched_second = np.convolve(k2, [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0])
    # first = K1 (*) [-1, 1] / dt; K1 has W - 1 taps; a linear velocity over one step averages [1/2, 1/2].
    k1 = -np.cumsum(first)[: window - 1] * dt
    matched_first = np.convolve(k1, [0.5, 0.5])
    return DerivativeFilter(window, dt, smooth, first, second, matched_second, matched_first)


def correlate_at(signal: np.ndarray, kernel: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Filter `signal` (T, ...) with `kernel` (W,) centred at sample indices `index` (M,) -> (M, ...).

    Indices must satisfy W//2 <= index < T - W//2. Vectorised as one strided dot product.
    """
    half = kernel.shape[0] // 2
    flat = signal.reshape(signal.shape[0], -1)
    windows = np.lib.stride_tricks.sliding_window_view(flat, kernel.shape[0], axis=0)  # (T-W+1, C, W)
    out = windows[index - half] @ kernel
    return out.reshape((index.shape[0], *signal.shape[1:]))


def correlate_valid(signal: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Filter along time, same length as `signal`, NaN where the window does not fit."""
    half = kernel.shape[0] // 2
    out = np.full(signal.shape, np.nan)
    index = np.arange(half, signal.shape[0] - half)
    if index.size:
        out[half : signal.shape[0] - half] = correlate_at(signal, kernel, index)
    return out


def position_noise_std(position: np.ndarray) -> float:
    """Estimate white measurement noise [m] on positions (T, 3) from a short local cubic fit.

    For white noise of variance s^2, p - SG0(p) has variance s^2 (1 - c0), c0 the central SG
    coefficient; real motion at mocap rates leaves almost nothing in a 7-sample cubic fit.
    """
    coefficients = savgol_coeffs(_NOISE_WINDOW, _SG_ORDER, deriv=0, use="dot")
    smoothed = correlate_valid(position, coefficients)
    half = _NOISE_WINDOW // 2
    deviation = (position - smoothed)[half : position.shape[0] - half]
    if deviation.size == 0:
        return 0.0
    # Median-based scale resists the odd mocap glitch.
    mad = np.median(np.abs(deviation - np.median(deviation, axis=0)), axis=0) * 1.4826
    return float(np.sqrt(np.mean(mad**2) / (1.0 - coefficients[half])))


def long_run_variance(series: np.ndarray, bandwidth: int) -> float:
    """Newey-West (Bartlett kernel) long-run variance of a 1-D series (n,), autocorrelation-robust."""
    x = series - series.mean()
    n = x.shape[0]
    bandwidth = int(min(max(bandwidth, 0), n - 1))
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spectrum = np.fft.rfft(x, size)
    autocovariance = np.fft.irfft(spectrum * np.conj(spectrum), size)[: bandwidth + 1] / n
    weights = 1.0 - np.arange(bandwidth + 1) / (bandwidth + 1.0)
    return float(autocovariance[0] + 2.0 * np.sum(weights[1:] * autocovariance[1:]))


def fractional_delay(signal: np.ndarray, delay_samples: float) -> np.ndarray:
    """signal(t - delay) on the same grid by linear interpolation, holding the first value before the start."""
    n = signal.shape[0]
    source = np.arange(n) - delay_samples
    return np.interp(source, np.arange(n), signal)


def first_order_lag(signal: np.ndarray, tau_samples: float) -> np.ndarray:
    """First-order lag of time constant `tau_samples` (in samples), started at rest on signal[0].

    Exact for a piecewise-linear input (trapezoidal hold), y' = (x - y)/tau.
    """
    from scipy.signal import lfilter

    if tau_samples <= 1e-6:
        return signal.copy()
    a = float(np.exp(-1.0 / tau_samples))
    # Exact response to a linear ramp between samples: y[k+1] = a y[k] + b0 x[k+1] + b1 x[k].
    b0 = 1.0 - tau_samples * (1.0 - a)
    b1 = tau_samples * (1.0 - a) - a
    zi = np.array([signal[0] * (1.0 - b0)])  # steady state y = x for a constant input
    out, _ = lfilter([b0, b1], [1.0, -a], signal, zi=zi)
    return np.asarray(out)
