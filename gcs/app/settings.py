"""Server settings: one pydantic model read from `configs/server/<name>.yaml`, overridden by flags."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from gcs.agents.registry import AgentKind
from gcs.config_files import load_yaml_model, resolve_config
from gcs.observers.recording_tap import RecordingConfig
from gcs.physical.settings import PhysicalSettings
from gcs.vehicle import StrictModel

SERVER_CONFIG_KIND = "server"
DEFAULT_SERVER_CONFIG = "default"

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Port = Annotated[int, Field(ge=0, le=65535)]


class SwarmGroupConfig(StrictModel):
    """A group of identical agents."""

    count: Annotated[int, Field(ge=1, le=10_000)]
    kind: AgentKind = "virtual"
    """`physical` (a real drone, or a simulated stand-in for one with backend `sim`) or `virtual`."""
    vehicle: str = "nuswarm"
    backend: Literal["sim", "mavlink"] = "sim"
    """How the group is flown: `sim` (the vectorized simulator) or `mavlink` (PX4 drones, or their
    emulator, with mocap poses; see `ServerSettings.physical`)."""
    collision_radius_m: PositiveFloat | None = None
    """Safety radius [m]; default: the vehicle config's collision_radius_m."""

    @model_validator(mode="after")
    def _mavlink_is_physical(self) -> SwarmGroupConfig:
        if self.backend == "mavlink" and self.kind != "physical":
            raise ValueError("backend mavlink is for physical agents (kind: physical)")
        return self


class RatesConfig(StrictModel):
    """Loop rates [Hz]; physics must be a whole multiple of control and planning."""

    physics_hz: PositiveFloat = 500.0
    control_hz: PositiveFloat = 50.0
    planning_hz: PositiveFloat = 10.0
    ui_hz: PositiveFloat = 30.0

    @model_validator(mode="after")
    def _multiples(self) -> RatesConfig:
        for name in ("control_hz", "planning_hz"):
            ratio = self.physics_hz / getattr(self, name)
            if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(f"physics_hz {self.physics_hz} must be a whole multiple of {name}")
        return self


class FlightConfig(StrictModel):
    """Take-off and landing profiles (see gcs.agents.flight.FlightSettings)."""

    takeoff_height_m: PositiveFloat = 1.5
    takeoff_speed_m_s: PositiveFloat = 0.6
    landing_speed_m_s: PositiveFloat = 0.35
    arrival_tolerance_m: PositiveFloat = 0.15
    settle_speed_m_s: PositiveFloat = 0.25


class TwinConfig(StrictModel):
    """Live shadow twins of the physical agents (gcs.observers.twins)."""

    nominal: bool = True
    """Fly a nominal twin (the agent's vehicle config, effects off) beside every physical agent."""
    resync_interval_s: PositiveFloat | None = 1.0
    """Re-synchronise each twin to its agent every this many seconds in flight [s], so the gap is a 1 s
    prediction error (the gap tool's horizon); None: only on the ground (the gap then drifts)."""
    fitted_vehicle: str | None = None
    """A twin vehicle config (from `gcs vehicle twin`, name or path) flown beside every physical agent."""


class ServerSettings(StrictModel):
    """Everything `gcs up` needs; the defaults are the embedded demo (forest, 3 physical + 3 virtual)."""

    host: str = "127.0.0.1"
    """Bind address of the REST API and the viser UI; keep 127.0.0.1 unless you mean it."""
    rest_port: Port = 8000
    viser_port: Port = 8080
    """viser moves to the next free port if this one is busy; the actual port is printed."""
    token: str | None = None
    """Bearer token for control actions; None generates one at start."""
    world: str = "forest"
    swarm: list[SwarmGroupConfig] = Field(
        default_factory=lambda: [
            SwarmGroupConfig(count=3, kind="physical", backend="mavlink"),
            SwarmGroupConfig(count=3, kind="virtual"),
        ]
    )
    planner: str = "pipeline"
    planner_config: dict[str, Any] | None = None
    controller: str = "rpt"
    controller_config: dict[str, Any] | None = None
    rates: RatesConfig = RatesConfig()
    flight: FlightConfig = FlightConfig()
    seed: int = 0
    start_spacing_m: PositiveFloat = 1.0
    """Spacing of the start grid in the world's start region [m] (shrunk when the swarm does not fit)."""
    formation_spacing_m: PositiveFloat = 1.0
    """Goal grid spacing when several agents get one goal [m]."""
    ui: bool = True
    """Serve the viser 3D view."""
    recording: RecordingConfig = RecordingConfig()
    """Session recording, on by default (`gcs up --no-record` turns it off)."""
    twins: TwinConfig = TwinConfig()
    """Shadow twins of the physical agents (nominal and fitted models flown on the same setpoints)."""
    physical: PhysicalSettings = PhysicalSettings()
    """Physical (mavlink) agents: links, mocap, and the emulated rig of the demo."""

    @property
    def agent_count(self) -> int:
        return sum(group.count for group in self.swarm)


def load_server_settings(name_or_path: str | Path = DEFAULT_SERVER_CONFIG, **overrides: Any) -> ServerSettings:
    """Settings from a config file (name or path), with `overrides` (flags) applied on top and validated."""
    settings = load_yaml_model(ServerSettings, resolve_config(SERVER_CONFIG_KIND, name_or_path))
    if overrides:
        settings = ServerSettings.model_validate({**settings.model_dump(), **overrides})
    return settings
