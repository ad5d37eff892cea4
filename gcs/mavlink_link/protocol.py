"""MAVLink 2 (pymavlink, common dialect) and the PX4 conventions both our link and our emulator use.

`MAVLINK20=1` must be set before pymavlink is first imported, so every module of the
project imports pymavlink through this one. PX4 custom modes follow DESIGN §9:
custom_mode = main << 16 | sub << 24, set with MAV_CMD_DO_SET_MODE (p1 = custom mode
enabled, p2 = main, p3 = sub).
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

MAV = mavlink
"""The pymavlink common dialect module (message classes, enums)."""

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
AUTOPILOT_COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
FORCE_DISARM_MAGIC = 21196
"""COMPONENT_ARM_DISARM param2 that disarms even in flight (PX4 kill)."""

# SET_POSITION_TARGET_LOCAL_NED type_mask bits (1 = ignore the field).
IGNORE_POSITION = 0b0000_0000_0111
IGNORE_VELOCITY = 0b0000_0011_1000
IGNORE_ACCELERATION = 0b0001_1100_0000
IGNORE_YAW = 0b0100_0000_0000
IGNORE_YAW_RATE = 0b1000_0000_0000

# SET_ATTITUDE_TARGET type_mask bits.
ATTITUDE_IGNORE_BODY_RATES = 0b0000_0111
ATTITUDE_IGNORE_ATTITUDE = 0b1000_0000


@dataclass(frozen=True, slots=True)
class Px4Mode:
    """A PX4 flight mode: main and sub mode numbers and its MAVSDK-style name."""

    name: str
    main: int
    sub: int = 0

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT custom_mode: main << 16 | sub << 24."""
        return (self.main << 16) | (self.sub << 24)


MANUAL = Px4Mode("MANUAL", 1)
ALTCTL = Px4Mode("ALTCTL", 2)
POSCTL = Px4Mode("POSCTL", 3)
AUTO_READY = Px4Mode("AUTO.READY", 4, 1)
AUTO_TAKEOFF = Px4Mode("AUTO.TAKEOFF", 4, 2)
AUTO_LOITER = Px4Mode("AUTO.LOITER", 4, 3)
AUTO_MISSION = Px4Mode("AUTO.MISSION", 4, 4)
AUTO_RTL = Px4Mode("AUTO.RTL", 4, 5)
AUTO_LAND = Px4Mode("AUTO.LAND", 4, 6)
ACRO = Px4Mode("ACRO", 5)
OFFBOARD = Px4Mode("OFFBOARD", 6)
STABILIZED = Px4Mode("STABILIZED", 7)

PX4_MODES = (
    MANUAL, ALTCTL, POSCTL, AUTO_READY, AUTO_TAKEOFF, AUTO_LOITER, AUTO_MISSION, AUTO_RTL, AUTO_LAND, ACRO,
    OFFBOARD, STABILIZED,
)  # fmt: skip
_BY_NUMBERS = {(m.main, m.sub): m for m in PX4_MODES}


def mode_from_numbers(main: int, sub: int) -> Px4Mode | None:
    """The mode of DO_SET_MODE p2/p3 (a main mode alone also matches its sub 0)."""
    return _BY_NUMBERS.get((main, sub)) or (_BY_NUMBERS.get((main, 0)) if main != 4 else None)


def mode_from_custom(custom_mode: int) -> Px4Mode | None:
    """Decode a HEARTBEAT custom_mode; None if it is not a PX4 mode we know."""
    return mode_from_numbers((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


def new_codec(system_id: int, component_id: int, signing_key: bytes | None = None) -> mavlink.MAVLink:
    """A pymavlink encoder/decoder (no file: callers send the packed bytes themselves).

    Args:
        system_id, component_id: our MAVLink address.
        signing_key: 32-byte MAVLink 2 signing secret; outgoing frames are signed and
            incoming unsigned or wrongly signed frames are rejected (counted as errors).
    """
    codec = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    codec.robust_parsing = True
    if signing_key is not None:
        if len(signing_key) != 32:
            raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(signing_key)}")
        codec.signing.secret_key = bytes(signing_key)
        codec.signing.sign_outgoing = True
        codec.signing.link_id = 0
        codec.signing.timestamp = signing_timestamp_now()
    return codec


def signing_timestamp_now() -> int:
    """MAVLink signing timestamp: 10 us units since 2015-01-01 00:00 UTC."""
    import time

    return int((time.time() - 1_420_070_400) * 100_000)


def pack(codec: mavlink.MAVLink, message: mavlink.MAVLink_message) -> bytes:
    """Encode `message` with the codec's address, sequence and signing."""
    buffer = message.pack(codec)
    codec.seq = (codec.seq + 1) % 256
    codec.total_packets_sent += 1
    return bytes(buffer)


def reset_parser(codec: mavlink.MAVLink) -> int:
    """Drop a partial frame left in the parser (a datagram ended mid-frame); returns the bytes dropped."""
    left = codec.buf_len()
    codec.buf = bytearray()
    codec.buf_index = 0
    codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    return left
