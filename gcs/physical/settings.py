"""Settings of physical agents: their MAVLink links, the motion-capture source and the emulator.

Part of `ServerSettings` (`physical:` in `configs/server/*.yaml`). Units: metres, seconds, Hz.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from gcs.mavlink_link.link import LinkConfig
from gcs.mavlink_link.setpoints import SetpointKind
from gcs.mocap.emulator import MocapEmulatorConfig
from gcs.vehicle import StrictModel

AUTO_URL = "auto"
"""A physical agent's URL when the emulator is started: a shared loopback port chosen at start."""


class PhysicalAgentConfig(StrictModel):
    """One physical agent (in the order of the swarm's `mavlink` agents).

    Attributes:
        url: MAVLink connection (udpin:HOST:PORT, udpout:, tcp:, serial:DEV:BAUD), or `auto`
            (the emulator's loopback port). Agents with the same URL share one connection.
        system_id: its MAVLink system id.
        rigid_body: its mocap rigid-body name.
    """

    url: str = AUTO_URL
    system_id: Annotated[int, Field(ge=1, le=255)]
    rigid_body: str = Field(min_length=1)


class MocapSettings(StrictModel):
    """Where poses of physical agents come from and how they are used."""

    backend: Literal["emulator", "udp", "vicon", "optitrack", "qualisys", "vrpn", "mock"] = "emulator"
    """`emulator` (poses of the emulated vehicles, needs `physical.emulate`), `udp` (our JSON pose
    stream) or a motioncapture system type."""
    hostname: str = "127.0.0.1"
    """Bind address (udp, emulator) or the mocap server (motioncapture types)."""
    port: Annotated[int, Field(ge=0, le=65535)] = 0
    """UDP pose-stream port (udp, emulator); 0 = any free port."""
    dropout_hold_s: Annotated[float, Field(gt=0.0)] = 0.3
    """No pose for this long -> the agent holds where it is, with the reason in its status [s]."""
    forward_rate_hz: Annotated[float, Field(ge=30.0, le=500.0)] = 50.0
    """Poses forwarded to each vehicle at most this often [Hz] (PX4 EKF2 wants >= 30 Hz)."""
    connect_timeout_s: Annotated[float, Field(gt=0.0)] = 5.0
    emulator: MocapEmulatorConfig = MocapEmulatorConfig()
    """Rate, noise, latency and random dropouts of the mocap emulator."""


class EmulatorSettings(StrictModel):
    """The PX4-compatible vehicle emulator `gcs up` starts for the physical agents."""

    vehicle: str = "nuswarm_physical"
    """Model it flies: the higher-fidelity 'physical' twin of the agents' nominal vehicle."""
    apply_effects: bool = True
    physics_rate_hz: Annotated[float, Field(ge=100.0, le=2000.0)] = 500.0
    """Emulated vehicles' physics rate [Hz]; each step costs ~1 ms for the whole rig, so 250 Hz halves its CPU."""
    in_process: bool = False
    """False: a child process (own CPU, like real hardware); True: threads in the server process."""
    startup_timeout_s: Annotated[float, Field(gt=0.0)] = 10.0
    """Wait this long for every emulated vehicle's first heartbeat [s]."""
    params: dict[str, float] = Field(default_factory=dict)
    """PX4 parameter overrides (e.g. COM_OF_LOSS_T)."""


class PhysicalSettings(StrictModel):
    """Physical agents: links, mocap and (for the demo and tests) the emulator."""

    emulate: bool = True
    """Start the PX4 emulator and the mocap emulator for the physical agents (the demo)."""
    agents: list[PhysicalAgentConfig] = Field(default_factory=list)
    """Per physical (mavlink) agent; empty = system ids 1..N, rigid bodies phys-<id>, URL auto."""
    link: LinkConfig = LinkConfig()
    """Link settings (heartbeat timeout, setpoint rate, e-stop level, mocap message); `connections` unused."""
    setpoints: SetpointKind = "position"
    attitude_gains: dict[str, str] = Field(default_factory=lambda: {"rpt": "rpt_mavlink"})
    """Attitude setpoints: controller name -> gains preset (configs/controllers/) for the physical agents.
    Their loop closes through mocap, the link and the autopilot (~65 ms emulated), which the virtual
    agents' gains do not tolerate; a controller not listed flies them with its ordinary config."""
    drag_feedforward: bool = True
    """Position setpoints: add the rotor drag of the agents' nominal vehicle at the reference velocity
    to the acceleration feed-forward (Gestelt eq. 4, as RPT does for virtual agents). Off, PX4's
    velocity integrator learns the drag in flight: the vehicle lags its trajectory and overshoots the goal."""
    mocap: MocapSettings = MocapSettings()
    emulator: EmulatorSettings = EmulatorSettings()
