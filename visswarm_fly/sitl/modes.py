"""PX4's flight modes and their encoding in HEARTBEAT.custom_mode.

PX4 packs its mode into the 32-bit `custom_mode` as a union
`{uint16 reserved; uint8 main_mode; uint8 sub_mode}`, little-endian, so
`custom_mode = main_mode << 16 | sub_mode << 24` (px4_custom_mode.h). The values below
are PX4's; MAVSDK, MAVProxy and QGroundControl decode them into mode names.
"""

from __future__ import annotations

from enum import Enum, IntEnum


class MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE_*."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7
    RATTITUDE = 8


class AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO_* (sub modes of MainMode.AUTO)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6
    FOLLOW_TARGET = 8
    PRECLAND = 9


class FlightMode(Enum):
    """The modes the stub flies, as (main mode, sub mode) pairs.

    POSCTL without an RC holds position, exactly like LOITER; it is the mode the stub
    falls back to when offboard setpoints stop (PX4's COM_OBL_RC_ACT=0 "position mode").
    """

    POSCTL = (MainMode.POSCTL, 0)
    OFFBOARD = (MainMode.OFFBOARD, 0)
    TAKEOFF = (MainMode.AUTO, AutoSubMode.TAKEOFF)
    LOITER = (MainMode.AUTO, AutoSubMode.LOITER)
    RTL = (MainMode.AUTO, AutoSubMode.RTL)
    LAND = (MainMode.AUTO, AutoSubMode.LAND)

    @property
    def main(self) -> int:
        return int(self.value[0])

    @property
    def sub(self) -> int:
        return int(self.value[1])

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode of this mode."""
        return encode_custom_mode(self.main, self.sub)


def encode_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4 custom_mode from its main and sub mode."""
    return (int(main_mode) & 0xFF) << 16 | (int(sub_mode) & 0xFF) << 24


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main mode, sub mode) of a PX4 custom_mode."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def flight_mode_from_request(main_mode: int, sub_mode: int) -> FlightMode | None:
    """The mode a DO_SET_MODE (param2 = main, param3 = sub) asks for, or None if the
    stub does not fly it (manual modes need an RC the stub does not have)."""
    if main_mode == MainMode.POSCTL:
        return FlightMode.POSCTL
    if main_mode == MainMode.OFFBOARD:
        return FlightMode.OFFBOARD
    if main_mode == MainMode.AUTO:
        for mode in (FlightMode.TAKEOFF, FlightMode.LOITER, FlightMode.RTL, FlightMode.LAND):
            if mode.sub == sub_mode:
                return mode
    return None
