"""Rotor constants from thrust-stand data (pure: `BenchData` in, fits with their uncertainty out).

Models (Gestelt section III; DESIGN §2), per rotor:
- thrust T = k_t w^2: least squares through the origin in x = w^2,
  k_t = sum(x T) / sum(x^2), standard error s / sqrt(sum(x^2)) with s^2 = SSE / (n - 1);
- reaction torque Q = k_m T (Gestelt's momentConstant, a length): the same fit of Q on T;
- current I = a + b (w / w_ref)^p (w_ref the largest measured speed), nonlinear least squares;
  the maximum rotor speed at a continuous current limit I_lim solves I(w) = I_lim,
  w_max = w_ref ((I_lim - a) / b)^(1 / p), its standard error by the delta method;
- motor lag: after a step of the command at t0 the speed follows the first-order response
  w(t) = w_f + (w_i - w_f) exp(-(t - t0) / tau) (the simulator's motor model, with separate
  time constants for spin-up and spin-down); w_i is free so a step between two samples is absorbed.

R^2 is the usual centred 1 - SSE / SST (for fits through the origin the uncentred form would
flatter the fit).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from gcs.identification.bench_data import CURRENT, MIN_STATIC_POINTS, SPEED, TIME, BenchData, BenchDataError

DEFAULT_CURRENT_LIMIT_A = 5.0
"""Continuous current limit [A] (Gestelt: 2700 rad/s at 5 A on NUSwarm)."""
STEP_THRESHOLD_FRACTION = 0.05
"""A command change larger than this fraction of the command's range starts a step."""
MIN_STEP_SAMPLES = 6
"""Samples a step segment needs for the three-parameter first-order fit."""
EXTRAPOLATION_MARGIN = 1.1
"""w_max beyond this factor times the largest measured speed is flagged as extrapolated."""
_INITIAL_TAU_S = 0.02


@dataclass(frozen=True)
class ProportionalFit:
    """y = value x through the origin.

    Attributes:
        value: slope; standard_error: its standard error (same unit).
        r_squared: centred coefficient of determination; residual_rms: RMS of y - value x (unit of y).
        count: samples used.
    """

    value: float
    standard_error: float
    r_squared: float
    residual_rms: float
    count: int

    @property
    def relative_error(self) -> float:
        return self.standard_error / abs(self.value)


@dataclass(frozen=True)
class CurrentFit:
    """I = a + b (w / reference_speed)^p and the speed at `limit_a`.

    Attributes:
        a [A], b [A], p [-], reference_speed_rad_s: the curve.
        limit_a: current limit [A]; max_speed_rad_s, max_speed_standard_error: w at the limit [rad/s].
        r_squared, residual_rms [A]; extrapolated: the limit lies beyond the measured speeds.
    """

    a: float
    b: float
    p: float
    reference_speed_rad_s: float
    limit_a: float
    max_speed_rad_s: float
    max_speed_standard_error: float
    r_squared: float
    residual_rms: float
    extrapolated: bool

    def current(self, speed_rad_s: np.ndarray) -> np.ndarray:
        return self.a + self.b * (np.asarray(speed_rad_s) / self.reference_speed_rad_s) ** self.p


@dataclass(frozen=True)
class StepResponse:
    """One first-order fit: step at `start_s` from `initial` to `final` [rad/s] with time constant `tau_s`."""

    start_s: float
    initial: float
    final: float
    tau_s: float
    tau_standard_error: float
    residual_rms: float

    @property
    def rising(self) -> bool:
        return self.final > self.initial


@dataclass(frozen=True)
class StepFit:
    """Spin-up and spin-down time constants [s] (mean over steps; standard error of that mean)."""

    tau_up_s: float | None
    tau_up_standard_error: float | None
    tau_down_s: float | None
    tau_down_standard_error: float | None
    steps: list[StepResponse] = field(default_factory=list)


@dataclass(frozen=True)
class BenchFit:
    """All fits of one bench file; optional parts are None when the data lacks their columns."""

    motor_constant: ProportionalFit
    moment_constant: ProportionalFit
    current: CurrentFit | None
    steps: StepFit | None
    max_measured_speed_rad_s: float
    source: str

    def summary(self) -> dict[str, object]:
        """Plain-data summary (the sidecar JSON), units in the key names."""
        kt, km = self.motor_constant, self.moment_constant
        out: dict[str, object] = {
            "source": self.source,
            "motor_constant": _proportional_dict(kt, "N s^2/rad^2"),
            "moment_constant_m": _proportional_dict(km, "m"),
            "max_measured_speed_rad_s": self.max_measured_speed_rad_s,
        }
        if self.current is not None:
            c = self.current
            out["current"] = {
                "model": "I = a + b (w / w_ref)^p", "a_A": c.a, "b_A": c.b, "p": c.p,
                "w_ref_rad_s": c.reference_speed_rad_s, "limit_A": c.limit_a, "max_speed_rad_s": c.max_speed_rad_s,
                "max_speed_standard_error_rad_s": c.max_speed_standard_error, "r_squared": c.r_squared,
                "residual_rms_A": c.residual_rms, "extrapolated": c.extrapolated,
            }
        if self.steps is not None:
            s = self.steps
            out["motor_time_constants"] = {
                "tau_up_s": s.tau_up_s, "tau_up_standard_error_s": s.tau_up_standard_error,
                "tau_down_s": s.tau_down_s, "tau_down_standard_error_s": s.tau_down_standard_error,
                "steps": len(s.steps),
            }
        return out

    def lines(self) -> list[str]:
        """Human-readable fit report, one statement per line."""
        kt, km = self.motor_constant, self.moment_constant
        lines = [
            f"k_t = {kt.value:.5g} ± {kt.standard_error:.2g} N s^2/rad^2 ({100 * kt.relative_error:.2f}%), "
            f"R^2 {kt.r_squared:.5f}, residual RMS {1e3 * kt.residual_rms:.3g} mN, n = {kt.count}",
            f"k_m = {km.value:.5g} ± {km.standard_error:.2g} m ({100 * km.relative_error:.2f}%), "
            f"R^2 {km.r_squared:.5f}, residual RMS {1e3 * km.residual_rms:.3g} mN m",
        ]
        if self.current is not None:
            c = self.current
            note = " (EXTRAPOLATED beyond the measured speeds)" if c.extrapolated else ""
            lines.append(
                f"max rotor speed {c.max_speed_rad_s:.0f} ± {c.max_speed_standard_error:.0f} rad/s at {c.limit_a:g} A"
                f"{note}; current fit I = {c.a:.3g} + {c.b:.3g} (w/{c.reference_speed_rad_s:.0f})^{c.p:.2f} A, "
                f"R^2 {c.r_squared:.4f}, residual RMS {c.residual_rms:.3g} A"
            )
        if self.steps is not None:
            s = self.steps
            for label, tau, se in (("up", s.tau_up_s, s.tau_up_standard_error),
                                   ("down", s.tau_down_s, s.tau_down_standard_error)):
                if tau is not None:
                    lines.append(f"tau_{label} = {tau:.4g} ± {se or 0.0:.2g} s "
                                 f"({sum(1 for r in s.steps if r.rising == (label == 'up'))} steps)")
        return lines


def _proportional_dict(fit: ProportionalFit, unit: str) -> dict[str, object]:
    return {"value": fit.value, "standard_error": fit.standard_error, "r_squared": fit.r_squared,
            "residual_rms": fit.residual_rms, "count": fit.count, "unit": unit}


def fit_proportional(x: np.ndarray, y: np.ndarray) -> ProportionalFit:
    """Least squares y = k x through the origin, with standard error and centred R^2."""
    sxx = float(np.sum(x * x))
    k = float(np.sum(x * y)) / sxx
    residual = y - k * x
    sse = float(np.sum(residual**2))
    n = int(x.shape[0])
    s2 = sse / max(n - 1, 1)
    sst = float(np.sum((y - np.mean(y)) ** 2))
    return ProportionalFit(
        value=k,
        standard_error=math.sqrt(s2 / sxx),
        r_squared=1.0 - sse / sst if sst > 0 else float("nan"),
        residual_rms=math.sqrt(sse / n),
        count=n,
    )


def fit_current(speed: np.ndarray, current: np.ndarray, limit_a: float, source: str = "bench data") -> CurrentFit:
    """Fit I = a + b (w / w_ref)^p and solve I(w_max) = limit_a (see the module docstring)."""
    reference = float(np.max(speed))
    u = speed / reference

    def model(u_: np.ndarray, a: float, b: float, p: float) -> np.ndarray:
        return a + b * u_**p

    start = (float(np.min(current)), float(np.max(current) - np.min(current)) or 1.0, 2.0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OptimizeWarning)
            popt, pcov = curve_fit(model, u, current, p0=start, bounds=([-np.inf, 1e-9, 0.5], [np.inf, np.inf, 6.0]))
    except RuntimeError as error:
        raise BenchDataError(f"{source}: column {CURRENT!r}: the current curve did not converge ({error})") from None
    a, b, p = (float(v) for v in popt)
    if limit_a <= a:
        raise BenchDataError(
            f"{source}: column {CURRENT!r}: the current limit {limit_a:g} A is below the no-load current {a:.3g} A"
        )

    def speed_at_limit(params: np.ndarray) -> float:
        a_, b_, p_ = params
        return reference * ((limit_a - a_) / b_) ** (1.0 / p_)

    w_max = float(speed_at_limit(popt))
    gradient = np.array([
        (speed_at_limit(popt + step) - speed_at_limit(popt - step)) / (2 * h)
        for step, h in ((np.eye(3)[i] * _relative_step(popt[i]), _relative_step(popt[i])) for i in range(3))
    ])
    variance = float(gradient @ pcov @ gradient) if np.all(np.isfinite(pcov)) else float("nan")
    residual = current - model(u, a, b, p)
    sse = float(np.sum(residual**2))
    sst = float(np.sum((current - np.mean(current)) ** 2))
    return CurrentFit(
        a=a, b=b, p=p, reference_speed_rad_s=reference, limit_a=limit_a, max_speed_rad_s=w_max,
        max_speed_standard_error=math.sqrt(max(variance, 0.0)),
        r_squared=1.0 - sse / sst if sst > 0 else float("nan"),
        residual_rms=math.sqrt(sse / current.shape[0]),
        extrapolated=bool(w_max > EXTRAPOLATION_MARGIN * reference),
    )


def _relative_step(value: float) -> float:
    return 1e-6 * max(abs(value), 1e-3)


def step_starts(command: np.ndarray) -> np.ndarray:
    """Indices where the command jumps by more than STEP_THRESHOLD_FRACTION of its range."""
    span = float(np.max(command) - np.min(command))
    if span <= 0:
        return np.zeros(0, dtype=int)
    return np.flatnonzero(np.abs(np.diff(command)) > STEP_THRESHOLD_FRACTION * span) + 1


def fit_step(time_s: np.ndarray, speed: np.ndarray) -> StepResponse | None:
    """First-order fit of one segment that starts at a command step (None if it does not converge)."""
    t = time_s - time_s[0]
    final_guess = float(np.mean(speed[-max(2, speed.shape[0] // 5):]))

    def model(t_: np.ndarray, initial: float, final: float, tau: float) -> np.ndarray:
        return final + (initial - final) * np.exp(-t_ / tau)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OptimizeWarning)
            popt, pcov = curve_fit(model, t, speed, p0=(float(speed[0]), final_guess, _INITIAL_TAU_S),
                                   bounds=([-np.inf, -np.inf, 1e-4], [np.inf, np.inf, 10.0]))
    except RuntimeError:
        return None
    initial, final, tau = (float(v) for v in popt)
    residual = speed - model(t, initial, final, tau)
    return StepResponse(
        start_s=float(time_s[0]), initial=initial, final=final, tau_s=tau,
        tau_standard_error=math.sqrt(max(float(pcov[2, 2]), 0.0)) if np.isfinite(pcov[2, 2]) else float("nan"),
        residual_rms=math.sqrt(float(np.mean(residual**2))),
    )


def fit_steps(time_s: np.ndarray, command: np.ndarray, speed: np.ndarray, source: str = "bench data") -> StepFit:
    """Time constants from every step of the command, rising and falling separately."""
    starts = step_starts(command)
    if starts.size == 0:
        raise BenchDataError(f"{source}: column {TIME!r} is given but the command never steps; no time constants")
    ends = np.append(starts[1:], command.shape[0])
    responses = []
    for start, end in zip(starts, ends, strict=True):
        if end - start < MIN_STEP_SAMPLES:
            continue
        response = fit_step(time_s[start:end], speed[start:end])
        if response is not None and abs(response.final - response.initial) > 0:
            responses.append(response)
    if not responses:
        raise BenchDataError(
            f"{source}: columns {TIME!r}/{SPEED!r}: no step lasts {MIN_STEP_SAMPLES} samples with a converged fit"
        )

    def combine(rising: bool) -> tuple[float | None, float | None]:
        taus = np.array([r.tau_s for r in responses if r.rising == rising])
        if taus.size == 0:
            return None, None
        if taus.size == 1:
            only = next(r for r in responses if r.rising == rising)
            return float(taus[0]), only.tau_standard_error
        return float(np.mean(taus)), float(np.std(taus, ddof=1) / math.sqrt(taus.size))

    up, up_se = combine(True)
    down, down_se = combine(False)
    return StepFit(up, up_se, down, down_se, responses)


def fit_bench(data: BenchData, *, current_limit_a: float = DEFAULT_CURRENT_LIMIT_A) -> BenchFit:
    """Every fit the columns of `data` support (see the module docstring)."""
    spinning = data.speed_rad_s > 0
    if int(np.count_nonzero(spinning)) < MIN_STATIC_POINTS:
        raise BenchDataError(f"{data.source}: column {SPEED!r}: fewer than {MIN_STATIC_POINTS} spinning samples")
    speed, thrust, torque = data.speed_rad_s[spinning], data.thrust_n[spinning], data.torque_n_m[spinning]
    motor = fit_proportional(speed**2, thrust)
    if motor.value <= 0:
        raise BenchDataError(f"{data.source}: column 'thrust_n': thrust does not increase with speed (k_t <= 0)")
    moment = fit_proportional(thrust, torque)
    current = None
    if data.current_a is not None:
        current = fit_current(speed, data.current_a[spinning], current_limit_a, data.source)
    steps = None
    if data.time_s is not None and data.command is not None:
        steps = fit_steps(data.time_s, data.command, data.speed_rad_s, data.source)
    return BenchFit(motor, moment, current, steps, float(np.max(speed)), data.source)
