"""Telemetry a PX4 multicopter sends, built from the emulated body (ENU -> NED via `frames`).

Rates follow PX4's onboard/offboard MAVLink profile closely enough for MAVSDK (DESIGN §9).
Global positions come from a flat-earth projection around a fixed origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs import frames
from gcs.mavlink_link.protocol import MAV
from gcs.px4_emulator.vehicle import Px4Behaviour

EARTH_RADIUS_M = 6_378_137.0
ORIGIN_LAT_DEG = 1.2966
"""Flat-earth origin (NUS, Singapore) of GLOBAL_POSITION_INT / HOME_POSITION [deg]."""
ORIGIN_LON_DEG = 103.7764
ORIGIN_ALT_M = 20.0
"""Origin altitude AMSL [m]."""
CELL_COUNT = 1
CELL_FULL_V = 4.2
CELL_EMPTY_V = 3.5
PX4_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
"""AUTOPILOT_VERSION flight_sw_version: v1.15.0 release."""
CAPABILITIES = (
    MAV.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | MAV.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | MAV.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | MAV.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)
SENSORS = (
    MAV.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | MAV.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | MAV.MAV_SYS_STATUS_SENSOR_3D_MAG
    | MAV.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | MAV.MAV_SYS_STATUS_SENSOR_GPS
    | MAV.MAV_SYS_STATUS_AHRS
)

# name -> period [s]; PX4 streams these by default on an onboard/offboard link.
STREAM_PERIODS_S = {
    "HEARTBEAT": 1.0,
    "ATTITUDE_QUATERNION": 1 / 50,
    "LOCAL_POSITION_NED": 1 / 30,
    "GLOBAL_POSITION_INT": 1 / 10,
    "GPS_RAW_INT": 1 / 5,
    "SYS_STATUS": 1 / 2,
    "EXTENDED_SYS_STATE": 1 / 5,
    "BATTERY_STATUS": 1.0,
    "HOME_POSITION": 2.0,
}


@dataclass(frozen=True, slots=True)
class BodyState:
    """One emulated body (ENU/FLU) at `time_s` since boot."""

    time_s: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    quaternion: np.ndarray
    body_rates_rad_s: np.ndarray
    battery_fraction: float


def _global(position_m: np.ndarray) -> tuple[int, int, int]:
    """lat, lon [degE7] and altitude AMSL [mm] of an ENU position."""
    lat = ORIGIN_LAT_DEG + math.degrees(position_m[1] / EARTH_RADIUS_M)
    lon = ORIGIN_LON_DEG + math.degrees(position_m[0] / (EARTH_RADIUS_M * math.cos(math.radians(ORIGIN_LAT_DEG))))
    return round(lat * 1e7), round(lon * 1e7), round((ORIGIN_ALT_M + position_m[2]) * 1000)


def heartbeat(behaviour: Px4Behaviour) -> MAV.MAVLink_message:
    base_mode = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if behaviour.armed:
        base_mode |= MAV.MAV_MODE_FLAG_SAFETY_ARMED
    state = MAV.MAV_STATE_ACTIVE if behaviour.armed else MAV.MAV_STATE_STANDBY
    if behaviour.terminated:
        state = MAV.MAV_STATE_FLIGHT_TERMINATION
    return MAV.MAVLink_heartbeat_message(
        MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_PX4, base_mode, behaviour.mode.custom_mode, state, 3
    )


def stream_message(name: str, behaviour: Px4Behaviour, body: BodyState) -> MAV.MAVLink_message:
    """The telemetry message `name` (a key of STREAM_PERIODS_S) for one vehicle now."""
    boot_ms = int(body.time_s * 1000) & 0xFFFFFFFF
    if name == "HEARTBEAT":
        return heartbeat(behaviour)
    if name == "ATTITUDE_QUATERNION":
        q = frames.quat_enu_flu_to_ned_frd(body.quaternion)
        rates = frames.flu_to_frd(body.body_rates_rad_s)
        return MAV.MAVLink_attitude_quaternion_message(boot_ms, *map(float, q), *map(float, rates), [0.0] * 4)
    if name == "LOCAL_POSITION_NED":
        p, v = frames.enu_to_ned(body.position_m), frames.enu_to_ned(body.velocity_m_s)
        return MAV.MAVLink_local_position_ned_message(boot_ms, *map(float, p), *map(float, v))
    if name == "GLOBAL_POSITION_INT":
        lat, lon, alt = _global(body.position_m)
        v = frames.enu_to_ned(body.velocity_m_s) * 100.0
        relative_mm = round((body.position_m[2] - behaviour.home_m[2]) * 1000)
        heading = float(frames.euler_frd_from_quat_ned(frames.quat_enu_flu_to_ned_frd(body.quaternion))[2])
        heading_cdeg = round(math.degrees(heading) % 360.0 * 100) % 36000
        return MAV.MAVLink_global_position_int_message(
            boot_ms, lat, lon, alt, relative_mm, round(v[0]), round(v[1]), round(v[2]), heading_cdeg
        )
    if name == "GPS_RAW_INT":
        lat, lon, alt = _global(body.position_m)
        return MAV.MAVLink_gps_raw_int_message(
            int(body.time_s * 1e6), MAV.GPS_FIX_TYPE_3D_FIX, lat, lon, alt, 80, 120, 0, 65535, 14
        )
    if name == "SYS_STATUS":
        voltage_mv = round(battery_voltage(body.battery_fraction) * 1000)
        return MAV.MAVLink_sys_status_message(
            SENSORS, SENSORS, SENSORS, 250, voltage_mv, 1000, round(body.battery_fraction * 100), 0, 0, 0, 0, 0, 0
        )
    if name == "EXTENDED_SYS_STATE":
        return MAV.MAVLink_extended_sys_state_message(MAV.MAV_VTOL_STATE_UNDEFINED, behaviour.landed_state())
    if name == "BATTERY_STATUS":
        cells = [round(battery_voltage(body.battery_fraction) * 1000 / CELL_COUNT)] * CELL_COUNT
        return MAV.MAVLink_battery_status_message(
            0, MAV.MAV_BATTERY_FUNCTION_ALL, MAV.MAV_BATTERY_TYPE_LIPO, 2500, [*cells, *([65535] * (10 - CELL_COUNT))],
            1000, -1, -1, round(body.battery_fraction * 100),
        )  # fmt: skip
    if name == "HOME_POSITION":
        return home_position(behaviour, body)
    raise ValueError(f"no telemetry stream {name!r}")


def home_position(behaviour: Px4Behaviour, body: BodyState) -> MAV.MAVLink_message:
    lat, lon, alt = _global(behaviour.home_m)
    home_ned = frames.enu_to_ned(behaviour.home_m)
    return MAV.MAVLink_home_position_message(
        lat, lon, alt, *map(float, home_ned), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(body.time_s * 1e6)
    )


def autopilot_version(system_id: int) -> MAV.MAVLink_message:
    return MAV.MAVLink_autopilot_version_message(
        CAPABILITIES, PX4_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x0011, 1000 + system_id
    )


def battery_voltage(fraction: float) -> float:
    """Pack voltage [V] of a linear LiPo model at charge `fraction`."""
    return CELL_COUNT * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * min(max(fraction, 0.0), 1.0))


def param_value(name: str, value: float, index: int, count: int) -> MAV.MAVLink_message:
    """PARAM_VALUE; PX4 parameters here are all REAL32."""
    return MAV.MAVLink_param_value_message(name.encode(), float(value), MAV.MAV_PARAM_TYPE_REAL32, count, index)
