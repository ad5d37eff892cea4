"""Build and start the physical agents of a station: MAVLink link, mocap source and (demo) emulated rig.

`build_physical` only constructs (no sockets bound, no threads); `PhysicalAgents.start`
binds the link and the mocap receiver, starts the emulated rig when `physical.emulate`
is on (on loopback ports chosen by the OS) and waits for every vehicle's first heartbeat.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gcs.mavlink_link.backend import MavlinkBackend
from gcs.mavlink_link.link import LinkConfig, MavlinkLink
from gcs.mavlink_link.setpoints import ThrustScale
from gcs.mocap.base import MocapSource
from gcs.mocap.motioncapture_backend import MotionCaptureSource
from gcs.mocap.udp_stream import UdpPoseSource
from gcs.physical.backend import PhysicalBackend
from gcs.physical.emulated_rig import EmulatedRig
from gcs.physical.settings import AUTO_URL, PhysicalAgentConfig, PhysicalSettings
from gcs.px4_emulator.emulator import EmulatorConfig

logger = logging.getLogger(__name__)

AUTO_BIND_URL = "udpin:127.0.0.1:0"
"""The shared loopback port of emulated vehicles (PX4 SITL style: the vehicles send to it)."""


@dataclass
class PhysicalAgents:
    """The physical agents' parts; `backend` goes into the fleet.

    Attributes:
        settings: the `physical` settings.
        agents: one config per agent (system id, rigid body, URL), fleet order.
        start_positions_m: (N, 3) where the agents stand [m; ENU] (the emulator puts its vehicles there).
        backend: the agents' backend.
        rig: the emulated rig once started (None for real drones).
        mocap: the mocap source once started.
        clock: monotonic time [s], the one the link and the mocap sources stamp with.
    """

    settings: PhysicalSettings
    agents: list[PhysicalAgentConfig]
    start_positions_m: np.ndarray
    backend: PhysicalBackend
    clock: Callable[[], float] = time.monotonic
    rig: EmulatedRig | None = None
    mocap: MocapSource | None = None
    started_in_s: float = field(default=float("nan"))

    @property
    def link(self) -> MavlinkLink:
        return self.backend.mavlink.link

    def start(self) -> None:
        """Bind sockets, start threads (and the rig), wait for every vehicle (TimeoutError if one is missing)."""
        began = self.clock()
        s = self.settings
        link = self.link
        link.start()
        self.mocap = self._mocap_source()
        self.mocap.on_pose(self.backend.on_pose)
        self.mocap.start()
        self.backend.resources.append(self.mocap.close)
        if s.emulate:
            self.rig = self._start_rig(self.mocap)
            self.backend.resources.append(self.rig.close)
            timeout = s.emulator.startup_timeout_s
        else:
            timeout = s.link.heartbeat_timeout_s * 4
        ids = [a.system_id for a in self.agents]
        if not link.wait_for_vehicles(ids, timeout):
            missing = [i for i in ids if not (snap := link.snapshot(i)) or not snap.link_ok]
            message = f"no heartbeat within {timeout:.1f} s from system id(s) {missing}"
            if s.emulate:
                raise TimeoutError(f"emulated vehicles did not start: {message}")
            logger.warning("%s; they show as link_lost until they answer", message)
        self.started_in_s = self.clock() - began

    def _start_rig(self, mocap: MocapSource) -> EmulatedRig:
        """The emulated vehicles, sending to the link's port, and the emulated mocap, sending to `mocap`."""
        s = self.settings
        port = self.link.connections[0].local_port
        if port is None:
            raise RuntimeError("the MAVLink link has no local UDP port for the emulator to send to")
        mocap_port = mocap.port if isinstance(mocap, UdpPoseSource) else s.mocap.port
        emulator = EmulatorConfig(
            count=len(self.agents),
            base_port=port,
            shared_port=True,
            system_id_base=self.agents[0].system_id,
            vehicle=s.emulator.vehicle,
            apply_effects=s.emulator.apply_effects,
            physics_rate_hz=s.emulator.physics_rate_hz,
            start_positions_m=[tuple(float(v) for v in row) for row in self.start_positions_m],  # type: ignore[misc]
            params=s.emulator.params,
        )
        return EmulatedRig(
            emulator, s.mocap.emulator, s.mocap.hostname, mocap_port, [a.rigid_body for a in self.agents],
            in_process=s.emulator.in_process,
        )  # fmt: skip

    def _mocap_source(self) -> MocapSource:
        m = self.settings.mocap
        if m.backend in ("emulator", "udp"):
            return UdpPoseSource(m.hostname, m.port, clock=self.clock)
        return MotionCaptureSource(m.backend, m.hostname, connect_timeout_s=m.connect_timeout_s, clock=self.clock)


def physical_agent_configs(
    settings: PhysicalSettings, count: int, first_system_id: int = 1
) -> list[PhysicalAgentConfig]:
    """The per-agent configs: given ones (checked against `count`), or generated for the emulator."""
    if settings.agents:
        if len(settings.agents) != count:
            raise ValueError(
                f"physical.agents lists {len(settings.agents)} agents; the swarm has {count} mavlink agents"
            )
        agents = list(settings.agents)
    else:
        agents = [
            PhysicalAgentConfig(system_id=first_system_id + i, rigid_body=f"phys-{i}") for i in range(count)
        ]
    ids = [a.system_id for a in agents]
    if len(set(ids)) != len(ids):
        raise ValueError(f"physical agents need distinct system ids, got {ids}")
    if settings.emulate:
        if any(a.url != AUTO_URL for a in agents):
            raise ValueError("with physical.emulate the agents' url must be 'auto' (the emulator's loopback port)")
        if ids != list(range(ids[0], ids[0] + len(ids))):
            raise ValueError(f"emulated vehicles need consecutive system ids, got {ids}")
        if settings.mocap.backend != "emulator":
            raise ValueError("physical.emulate needs mocap.backend 'emulator' (poses of the emulated vehicles)")
    elif any(a.url == AUTO_URL for a in agents):
        raise ValueError("without physical.emulate every physical agent needs a MAVLink url")
    elif settings.mocap.backend == "emulator":
        raise ValueError("mocap.backend 'emulator' needs physical.emulate (there is nothing to watch)")
    return agents


def build_physical(
    settings: PhysicalSettings,
    count: int,
    start_positions_m: np.ndarray,
    thrust_scale: ThrustScale | None,
    clock: Callable[[], float] = time.monotonic,
    drag_1_s: np.ndarray | None = None,
) -> PhysicalAgents:
    """The physical agents' backend and parts, not started (see `PhysicalAgents.start`).

    Args:
        settings: the `physical` settings.
        count: number of mavlink agents in the swarm.
        start_positions_m: (count, 3) start positions [m; ENU].
        thrust_scale: for attitude setpoints (None for position setpoints).
        clock: monotonic time [s].
        drag_1_s: (count,) mass-normalised rotor drag of each agent's nominal vehicle [1/s], compensated in
            the position setpoints' acceleration feed-forward when `settings.drag_feedforward` (None: not).
    """
    agents = physical_agent_configs(settings, count)
    urls: list[str] = []
    for agent in agents:
        url = AUTO_BIND_URL if agent.url == AUTO_URL else agent.url
        if url not in urls:
            urls.append(url)
    link_config = LinkConfig.model_validate({**settings.link.model_dump(), "connections": urls})
    link = MavlinkLink(link_config, clock=clock)
    mavlink = MavlinkBackend(
        link,
        [a.system_id for a in agents],
        setpoints=settings.setpoints,
        thrust_scale=thrust_scale,
        own_link=True,
        initial_positions_m=start_positions_m,
        drag_1_s=np.repeat(np.asarray(drag_1_s, dtype=float)[:, None], 2, axis=1)
        if drag_1_s is not None and settings.drag_feedforward
        else None,
    )
    backend = PhysicalBackend(
        mavlink,
        [a.rigid_body for a in agents],
        dropout_hold_s=settings.mocap.dropout_hold_s,
        forward_rate_hz=settings.mocap.forward_rate_hz,
        clock=clock,
    )
    return PhysicalAgents(settings, agents, np.asarray(start_positions_m, dtype=float), backend, clock)

