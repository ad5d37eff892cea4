"""Independent client check: MAVSDK 4.x (C++ MAVSDK) flies our PX4 emulator over real UDP on loopback."""

from __future__ import annotations

import asyncio
import socket

import pytest

from gcs.px4_emulator.emulator import EmulatorConfig, VehicleEmulator

pytestmark = pytest.mark.integration
TOLERANCE_M = 0.15


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def fly_with_mavsdk(port: int) -> dict[str, object]:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
    from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

    seen: dict[str, object] = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK did not accept the emulator as an autopilot"
        telemetry, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        async for position in telemetry.subscribe_position_velocity_ned():
            seen["start_down_m"] = position.position.down_m
            break
        async for attitude in telemetry.subscribe_attitude_quaternion():
            seen["attitude_w"] = attitude.w
            break
        async for mode in telemetry.subscribe_flight_mode():
            seen["mode"] = FlightMode(mode).name
            break
        await action.arm()
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -1.0, 0.0))
        await offboard.start()
        await offboard.set_position_ned(PositionNedYaw(1.0, 0.5, -1.5, 0.0))
        async for pv in telemetry.subscribe_position_velocity_ned():
            p = pv.position
            error = max(abs(p.north_m - 1.0), abs(p.east_m - 0.5), abs(p.down_m + 1.5))
            if error < TOLERANCE_M:
                seen["reached"] = (p.north_m, p.east_m, p.down_m)
                break
        async for mode in telemetry.subscribe_flight_mode():
            seen["flight_mode"] = FlightMode(mode).name
            break
        await action.land()
        async for in_air in telemetry.subscribe_in_air():
            if not in_air:
                break
        async for armed in telemetry.subscribe_armed():
            if not armed:
                seen["disarmed_after_landing"] = True
                break
    return seen


def test_mavsdk_arms_flies_offboard_and_lands():
    port = free_udp_port()
    with VehicleEmulator(EmulatorConfig(count=1, base_port=port)):
        seen = asyncio.run(asyncio.wait_for(fly_with_mavsdk(port), timeout=25.0))
    assert seen["start_down_m"] == pytest.approx(0.0, abs=0.05)
    assert seen["flight_mode"] == "OFFBOARD"
    assert seen["mode"] == "POSCTL"
    assert "reached" in seen
    assert seen["disarmed_after_landing"] is True
