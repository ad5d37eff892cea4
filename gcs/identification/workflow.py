"""The modelling loop on our Simulator: fly manoeuvres, log them like mocap, diagnose the gap, build the twin, score it.

Used by the end-to-end tests of issue #8 and by `gcs vehicle report` (docs/vehicle-modelling.md).

Flights are closed-loop: every vehicle (the "physical" one, its nominal model, its twin) flies
the same references with the same controller, whose gains and drag compensation come from
the *nominal* config (the real drone's controller only knows the nominal model). Each
(vehicle, manoeuvre) pair is its own flight, a 1-step `Campaign` with hover gaps; all pairs fly
in one vectorized `Simulator`, `BATCH_SPACING_M` apart so they cannot interact.
The twin's quality is the RMS distance between its trajectory and the physical drone's on
the same held-out references (`trajectory_error`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.control.registry import make_controller
from gcs.flightlog import FlightLog
from gcs.geometry import quat_multiply, quat_normalize
from gcs.headless.loop import fly
from gcs.identification.campaign import Campaign
from gcs.identification.manoeuvres import Manoeuvre
from gcs.sim2real.diagnose import Diagnosis, diagnose
from gcs.sim_agents import Simulator
from gcs.types import QuadState, TrajectorySample
from gcs.vehicle import VehicleConfig, VehicleParams
from gcs.virtual_world.geofence import AxisAlignedBox

BATCH_SPACING_M = 200.0
"""Flights sharing one vectorized simulator sit this far apart along x [m]."""
DEFAULT_CONTROL_RATE_HZ = 100.0
DEFAULT_POSITION_NOISE_M = 1e-3
"""Mocap position noise added to the logs [m] (1 mm, a typical Vicon/OptiTrack figure)."""
DEFAULT_ATTITUDE_NOISE_RAD = 1.5e-3
DEFAULT_GAP_S = 1.0


@dataclass(frozen=True)
class ManoeuvreFlight:
    """One vehicle flying one manoeuvre.

    Attributes:
        vehicle: config name; manoeuvre: manoeuvre name.
        t: [s] (T,); position: true positions [m; ENU] (T, K, 3) for its K agents.
        logs: one flight log per agent (positions with mocap noise), DESIGN §8.
    """

    vehicle: str
    manoeuvre: str
    t: np.ndarray
    position: np.ndarray
    logs: tuple[FlightLog, ...]


@dataclass(frozen=True, eq=False)
class _Stacked:
    """Several campaigns side by side: agents concatenated, each campaign shifted by its offset."""

    campaigns: tuple[Campaign, ...]
    offsets: np.ndarray

    def __call__(self, t: float) -> TrajectorySample:
        parts = [c.sample(t) for c in self.campaigns]
        shift = [np.broadcast_to(o, (c.count, 3)) for c, o in zip(self.campaigns, self.offsets, strict=True)]
        return TrajectorySample(
            position=np.concatenate([p.position + s for p, s in zip(parts, shift, strict=True)]),
            velocity=np.concatenate([p.velocity for p in parts]),
            acceleration=np.concatenate([p.acceleration for p in parts]),
            yaw=np.concatenate([p.yaw for p in parts]),
            yaw_rate=np.concatenate([p.yaw_rate for p in parts]),
            jerk=np.concatenate([p.jerk for p in parts]),
        )


def fly_manoeuvres(
    vehicles: Sequence[VehicleConfig],
    manoeuvres: Sequence[Manoeuvre],
    geofence: AxisAlignedBox,
    *,
    controller_vehicle: VehicleConfig,
    rng: np.random.Generator,
    controller: str = "rpt",
    controller_config: Any = None,
    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ,
    gap_s: float = DEFAULT_GAP_S,
    position_noise_m: float = DEFAULT_POSITION_NOISE_M,
    attitude_noise_rad: float = DEFAULT_ATTITUDE_NOISE_RAD,
) -> list[list[ManoeuvreFlight]]:
    """Every vehicle flies every manoeuvre (closed loop, one simulation); result[v][m]."""
    campaigns: list[Campaign] = []
    configs: list[VehicleConfig] = []
    offsets: list[np.ndarray] = []
    owners: list[tuple[int, int]] = []
    for v, vehicle in enumerate(vehicles):
        for m, manoeuvre in enumerate(manoeuvres):
            campaign = Campaign.build(manoeuvre.start_positions, [(manoeuvre, range(manoeuvre.count))], geofence,
                                      gap_s=gap_s)
            campaigns.append(campaign)
            configs += [vehicle] * manoeuvre.count
            offsets.append(np.array([BATCH_SPACING_M * len(offsets), 0.0, 0.0]))
            owners.append((v, m))
    duration = max(c.duration_s for c in campaigns)
    reference = _Stacked(tuple(campaigns), np.stack(offsets))
    start = reference(0.0).position
    state = QuadState.at_rest(start, rotor_speed_rad_s=np.array([c.hover_rotor_speed_rad_s for c in configs]))
    sim = Simulator(configs, initial_state=state, seed=int(rng.integers(1 << 31)))
    control = make_controller(controller, VehicleParams.repeat(controller_vehicle, len(configs)), controller_config)
    record = fly(sim, control, reference, duration, control_rate_hz=control_rate_hz)
    result: list[list[ManoeuvreFlight]] = [[] for _ in vehicles]
    first = 0
    for campaign, offset, (v, m) in zip(campaigns, offsets, owners, strict=True):
        agents = list(range(first, first + campaign.count))
        first += campaign.count
        keep = record.t <= campaign.duration_s + 1e-9
        position = record.position[keep][:, agents] - offset
        logs = []
        for k, agent in enumerate(agents):
            # The sidecar mass is what the operator believes (the nominal config), as with a real drone.
            meta = {"mass": controller_vehicle.mass_kg, "vehicle": vehicles[v].name,
                    "agent_id": f"{manoeuvres[m].name}-{k}", "flight": f"{vehicles[v].name}-{manoeuvres[m].name}",
                    "manoeuvre": manoeuvres[m].name}
            log = record.flight_log(agent, meta)
            logs.append(_as_measured(log, keep, offset, rng, position_noise_m, attitude_noise_rad))
        result[v].append(ManoeuvreFlight(vehicles[v].name, manoeuvres[m].name, record.t[keep], position, tuple(logs)))
    return result


def _as_measured(
    log: FlightLog, keep: np.ndarray, offset: np.ndarray, rng: np.random.Generator, position_noise_m: float,
    attitude_noise_rad: float,
) -> FlightLog:
    """The log in its own frame (offset removed) with mocap noise on position and attitude."""
    count = int(np.count_nonzero(keep))
    position = log.position[keep] - offset + rng.normal(0.0, position_noise_m, (count, 3))
    small = rng.normal(0.0, attitude_noise_rad / 2.0, (count, 3))
    wobble = quat_normalize(np.concatenate([np.ones((count, 1)), small], axis=1))
    reference = None
    if log.reference is not None:
        reference = log.reference[keep].copy()
        reference[:, :3] -= offset
    return FlightLog(
        t=log.t[keep], position=position, quaternion=quat_normalize(quat_multiply(log.quaternion[keep], wobble)),
        thrust=log.thrust[keep], velocity=None, body_rates=None, reference=reference, meta=dict(log.meta),
        source=f"{log.meta['flight']}-{log.meta['agent_id']}.csv",
    )


def trajectory_error(model: ManoeuvreFlight, physical: ManoeuvreFlight) -> float:
    """RMS over time and agents of |p_model - p_physical| [m] (true positions, same references)."""
    count = min(model.t.shape[0], physical.t.shape[0])
    difference = model.position[:count] - physical.position[:count]
    return float(np.sqrt(np.mean(np.sum(difference**2, axis=-1))))


def identify(
    fit: Sequence[ManoeuvreFlight], holdout: Sequence[ManoeuvreFlight], nominal: VehicleConfig, **kwargs: Any
) -> Diagnosis:
    """Run the gap tool (`gcs.sim2real.diagnose`) on the physical flights; each flight is one group."""
    return diagnose([list(f.logs) for f in fit], [list(f.logs) for f in holdout], vehicle=nominal, **kwargs)

