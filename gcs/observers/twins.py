"""Live shadow twins: a simulated copy of each physical agent, flown by the setpoints the agent gets.

A `ShadowTwins` set is one vectorized `Simulator` for K physical agents (rows of the fleet)
with their own vehicle configs: the *nominal* twins fly the agents' configs with every effect
off (what the simulator believes), a *fitted* set flies a twin config from `gcs vehicle twin`
(nominal + the effects the gap tool found). Each control tick the station hands them the same
`AttitudeTarget` and motor modes it sends to the real agents; between ticks they step with the
physics. A twin is re-synchronised to its real agent's state while the agent is on the ground
or its motors are not flying (so every take-off starts from the real state) and, when
`resync_interval_s` is set, every that many seconds in flight, so the gap |p_real - p_twin|
stays a short-horizon prediction error instead of a drift. Twins are not agents: no planner,
no collision checks, not in the agent list.

A twin is stepped by the same inner loop and physics as the simulated stand-ins
(`SimulatedBackend`), so a stand-in whose model equals the nominal one has a gap of ~0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gcs.agents.backend import MotorMode, Telemetry
from gcs.agents.simulated import SimulatedBackend
from gcs.sim_agents import InnerLoopState, Simulator
from gcs.types import AttitudeTarget, QuadState, TrajectorySample
from gcs.vehicle import VehicleConfig

if TYPE_CHECKING:
    from gcs.station.station import Station

NOMINAL = "nominal"
FITTED = "fitted"
_STATE_FIELDS = ("position", "velocity", "quaternion", "body_rates", "rotor_speeds")


@dataclass(frozen=True, slots=True)
class TwinSnapshot:
    """One twin set at one instant; K rows, one per twinned physical agent.

    Attributes:
        name: "nominal" or "fitted".
        rows: fleet indices of the agents (K,).
        vehicles: vehicle config name of each twin (K,).
        position_m: twin positions [m; ENU] (K, 3).
        quaternion: twin attitudes wxyz body->world (K, 4).
        gap_m: |p_real - p_twin| now [m] (K,).
        peak_gap_m: largest gap since the last re-synchronisation [m] (K,).
        since_resync_s: time since the last re-synchronisation [s] (K,).
        flying: (K,) bool, the twin flies free (not held at the real state).
        resync_interval_s: periodic re-synchronisation in flight [s], None when off.
    """

    name: str
    rows: np.ndarray
    vehicles: tuple[str, ...]
    position_m: np.ndarray
    quaternion: np.ndarray
    gap_m: np.ndarray
    peak_gap_m: np.ndarray
    since_resync_s: np.ndarray
    flying: np.ndarray
    resync_interval_s: float | None


class _TwinBackend(SimulatedBackend):
    """A simulated backend whose rows can be put back to given states."""

    def resync(self, mask: np.ndarray, state: QuadState, clear: np.ndarray) -> None:
        """Rows `mask` take `state`; rows `clear` also lose their inner-loop memory (on the ground).

        In flight the twin keeps its own rate-loop integral: it is its best estimate of the real
        one, and zeroing it at every re-synchronisation would add a transient the agent never had.
        """
        sim = self.simulator
        current = sim.state
        merged = {
            name: np.where(mask[:, None], getattr(state, name), getattr(current, name)) for name in _STATE_FIELDS
        }
        sim.reset(QuadState(**merged))
        loop, wipe = self._loop, (mask & clear)[:, None]
        self._loop = InnerLoopState(
            rate_integral=np.where(wipe, 0.0, loop.rate_integral),
            previous_rates=np.where(mask[:, None], sim.state.body_rates, loop.previous_rates),
            saturated_positive=np.where(wipe, False, loop.saturated_positive),
            saturated_negative=np.where(wipe, False, loop.saturated_negative),
        )


class ShadowTwins:
    """Twins of the fleet rows `rows`, flown by the setpoints of those rows.

    Args:
        name: "nominal" or "fitted" (shown in the UI and REST).
        rows: fleet indices of the twinned agents (K,).
        configs: one vehicle config per row.
        initial_state: the real agents' states now (K rows).
        rate_hz: physics rate [Hz] (the station's).
        ground_z_m: ground height [m].
        apply_effects: fly the configs' effects (fitted twins) or not (nominal twins).
        resync_interval_s: re-synchronise in flight every this many seconds; None: only on the ground.
    """

    def __init__(
        self,
        name: str,
        rows: Sequence[int] | np.ndarray,
        configs: Sequence[VehicleConfig],
        initial_state: QuadState,
        *,
        rate_hz: float,
        ground_z_m: float,
        apply_effects: bool,
        resync_interval_s: float | None = None,
    ) -> None:
        self.name = name
        self.rows = np.asarray(rows, dtype=int)
        if self.rows.size != len(configs) or self.rows.size == 0:
            raise ValueError(f"{name} twins: need one vehicle config per row, got {len(configs)} for {self.rows.size}")
        if resync_interval_s is not None and not resync_interval_s > 0.0:
            raise ValueError(f"resync_interval_s must be > 0 or None, got {resync_interval_s}")
        self.vehicles = tuple(config.name for config in configs)
        simulator = Simulator(
            list(configs), rate_hz=rate_hz, initial_state=initial_state, ground_z_m=ground_z_m,
            apply_effects=apply_effects,
        )
        self._backend = _TwinBackend(simulator, name=f"{name}-twins")
        self._backend.arm(np.ones(self.count, dtype=bool))  # modes come from the real agents' setpoints
        self.resync_interval_s = resync_interval_s
        k = self.count
        self._time_s = 0.0
        self._resynced_at_s = np.zeros(k)
        self._gap_m = np.zeros(k)
        self._peak_gap_m = np.zeros(k)
        self._flying = np.zeros(k, dtype=bool)
        self.resyncs = 0
        """Re-synchronisations in flight (periodic), for the health view."""

    @property
    def count(self) -> int:
        return int(self.rows.size)

    @property
    def state(self) -> QuadState:
        return self._backend.simulator.state

    def advance(self, steps: int) -> None:
        """Step the twins' physics with the held setpoints (call with the station's physics ticks)."""
        self._backend.advance(steps)

    def track(
        self, time_s: float, telemetry: Telemetry, attitude: AttitudeTarget, reference: TrajectorySample,
        modes: np.ndarray,
    ) -> None:
        """Control tick: measure the gap, re-synchronise where due, hand over this tick's setpoints.

        Args:
            time_s: station time [s].
            telemetry: the whole fleet now (N rows; the twins take their rows).
            attitude: the setpoints the real agents get now (N rows).
            reference: the references they came from (N rows).
            modes: MotorMode (N,) of the real agents.
        """
        rows = self.rows
        self._time_s = time_s
        real = telemetry.state
        real_position = real.position[rows]
        self._gap_m = np.linalg.norm(real_position - self.state.position, axis=1)
        self._peak_gap_m = np.maximum(self._peak_gap_m, self._gap_m)
        row_modes = np.asarray(modes)[rows]
        held = telemetry.on_ground[rows] | (row_modes != MotorMode.FLY)
        due = held.copy()
        if self.resync_interval_s is not None:
            periodic = ~held & (time_s - self._resynced_at_s >= self.resync_interval_s - 1e-9)
            self.resyncs += int(periodic.sum())
            due |= periodic
        if due.any():
            self._resync(due, real, rows, held)
            self._gap_m[due] = 0.0
            self._peak_gap_m[due] = 0.0
            self._resynced_at_s[due] = time_s
        self._flying = ~held
        self._backend.send_setpoints(attitude.rows(rows), reference.rows(rows), row_modes)

    def _resync(self, mask: np.ndarray, real: QuadState, rows: np.ndarray, clear: np.ndarray) -> None:
        state = {name: getattr(real, name)[rows] for name in _STATE_FIELDS}
        # Telemetry of real vehicles may not carry rotor speeds (zeros): keep the twin's own then.
        known = np.any(state["rotor_speeds"] > 0.0, axis=1) | ~np.asarray(self._flying)
        state["rotor_speeds"] = np.where(known[:, None], state["rotor_speeds"], self.state.rotor_speeds)
        self._backend.resync(mask, QuadState(**state), clear)

    def snapshot(self) -> TwinSnapshot:
        state = self.state
        return TwinSnapshot(
            name=self.name,
            rows=self.rows.copy(),
            vehicles=self.vehicles,
            position_m=state.position.copy(),
            quaternion=state.quaternion.copy(),
            gap_m=self._gap_m.copy(),
            peak_gap_m=self._peak_gap_m.copy(),
            since_resync_s=self._time_s - self._resynced_at_s,
            flying=self._flying.copy(),
            resync_interval_s=self.resync_interval_s,
        )


class TwinSet:
    """The nominal twins of every physical agent and an optional fitted set, stepped together.

    Args:
        nominal: the nominal twins (None when the fleet has no physical agent or they are off).
        rate_hz, ground_z_m, resync_interval_s: used for fitted twins loaded later.
    """

    def __init__(
        self, nominal: ShadowTwins | None, *, rate_hz: float, ground_z_m: float, resync_interval_s: float | None
    ) -> None:
        self.sets: dict[str, ShadowTwins] = {} if nominal is None else {NOMINAL: nominal}
        self.rate_hz, self.ground_z_m, self.resync_interval_s = rate_hz, ground_z_m, resync_interval_s
        self._physics_time_s = 0.0

    # -- the station's tap interface (told after every physics batch and control tick) ------------
    def after_physics(self, station: Station) -> None:
        steps = round((station.time_s - self._physics_time_s) * self.rate_hz)
        self._physics_time_s = station.time_s
        if steps > 0:
            self.advance(steps)

    def after_control(self, station: Station, time_s: float) -> None:
        if station.attitude is not None:
            self.track(time_s, station.telemetry, station.attitude, station.reference, station.flight.motor_modes())

    def advance(self, steps: int) -> None:
        for twins in self.sets.values():
            twins.advance(steps)

    def track(
        self, time_s: float, telemetry: Telemetry, attitude: AttitudeTarget, reference: TrajectorySample,
        modes: np.ndarray,
    ) -> None:
        for twins in self.sets.values():
            twins.track(time_s, telemetry, attitude, reference, modes)

    def load_fitted(self, rows: Sequence[int] | np.ndarray, config: VehicleConfig, fleet: QuadState) -> ShadowTwins:
        """Replace the fitted set by twins of `config` (effects on) for fleet `rows`, starting at their states.

        Args:
            rows: fleet indices of the physical agents to twin.
            config: the twin vehicle config.
            fleet: the whole fleet's state now (N rows).
        """
        rows = np.asarray(rows, dtype=int)
        if rows.size == 0:
            raise ValueError("fitted twins need at least one physical agent")
        state = fleet.rows(rows)
        twins = ShadowTwins(
            FITTED, rows, [config] * rows.size, state, rate_hz=self.rate_hz, ground_z_m=self.ground_z_m,
            apply_effects=True, resync_interval_s=self.resync_interval_s,
        )
        self.sets[FITTED] = twins
        return twins

    def drop(self, name: str) -> bool:
        return self.sets.pop(name, None) is not None

    def snapshots(self) -> list[TwinSnapshot]:
        return [twins.snapshot() for twins in self.sets.values()]


def build_twins(
    physical_rows: np.ndarray, configs: Sequence[VehicleConfig], state: QuadState, *, rate_hz: float,
    ground_z_m: float, nominal: bool = True, resync_interval_s: float | None = None,
    fitted: VehicleConfig | None = None,
) -> TwinSet:
    """The twin set of a fleet: nominal twins of `physical_rows` (configs and state: the whole fleet, N rows).

    Args:
        physical_rows: fleet indices of the physical agents.
        configs: the fleet's vehicle configs (N).
        state: the fleet's state now (N rows).
        rate_hz: physics rate [Hz].
        ground_z_m: ground height [m].
        nominal: fly nominal twins.
        resync_interval_s: periodic re-synchronisation in flight [s] (None: on the ground only).
        fitted: a twin vehicle config flown beside every physical agent, or None.
    """
    rows = np.asarray(physical_rows, dtype=int)
    twins = None
    if nominal and rows.size:
        rows_state = state.rows(rows)
        twins = ShadowTwins(
            NOMINAL, rows, [configs[i] for i in rows], rows_state, rate_hz=rate_hz, ground_z_m=ground_z_m,
            apply_effects=False, resync_interval_s=resync_interval_s,
        )
    twin_set = TwinSet(twins, rate_hz=rate_hz, ground_z_m=ground_z_m, resync_interval_s=resync_interval_s)
    if fitted is not None and rows.size:
        twin_set.load_fitted(rows, fitted, state)
    return twin_set
