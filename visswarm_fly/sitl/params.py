"""PX4's parameters that the stub implements: names, defaults, types and limits.

The physics and the state machine read their limits from this table, so a PARAM_SET
changes how the vehicle flies (e.g. a test shortens COM_DISARM_PRFLT). Values travel in
PARAM_VALUE.param_value as PX4 sends them: REAL32 as the float itself, INT32 with its
four bytes copied into the float ("bytewise" encoding, advertised in AUTOPILOT_VERSION
by MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: PX4 name, default, MAV_PARAM_TYPE and accepted range (inclusive)."""

    name: str
    default: float
    kind: int
    minimum: float
    maximum: float
    unit: str
    description: str


# PX4 defaults (v1.14). Units as in PX4's parameter reference.
PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.0, 80.0, "m", "takeoff altitude above home"),
    # PX4's GF_MAX_VER_DIST defaults to 0 (no limit); the stub always has a ceiling, so
    # NAV_TAKEOFF / DO_REPOSITION far above home are DENIED rather than flown.
    ParamSpec("GF_MAX_VER_DIST", 500.0, REAL32, 10.0, 10000.0, "m",
              "highest takeoff or reposition above home (beyond: MAV_RESULT_DENIED)"),
    ParamSpec("COM_OF_LOSS_T", 1.0, REAL32, 0.0, 60.0, "s", "offboard setpoint loss timeout"),
    ParamSpec("COM_OBL_RC_ACT", 0, INT32, 0, 7, "",
              "offboard loss action: 0,1,2 position hold, 3 RTL, 4 land, 5 hold, 6,7 hold"),
    ParamSpec("COM_DISARM_LAND", 2.0, REAL32, -1.0, 20.0, "s",
              "auto-disarm this long after landing (<= 0 off)"),
    ParamSpec("COM_DISARM_PRFLT", 10.0, REAL32, -1.0, 20.0, "s",
              "auto-disarm this long after arming without takeoff (<= 0 off)"),
    ParamSpec("MPC_XY_VEL_MAX", 12.0, REAL32, 0.0, 20.0, "m/s", "max horizontal speed"),
    ParamSpec("MPC_Z_VEL_MAX_UP", 3.0, REAL32, 0.5, 8.0, "m/s", "max climb speed"),
    ParamSpec("MPC_Z_VEL_MAX_DN", 1.5, REAL32, 0.5, 4.0, "m/s", "max descent speed"),
    ParamSpec("MPC_ACC_HOR_MAX", 5.0, REAL32, 2.0, 15.0, "m/s^2", "max horizontal accel"),
    ParamSpec("MPC_ACC_UP_MAX", 4.0, REAL32, 1.0, 15.0, "m/s^2", "max upward accel"),
    ParamSpec("MPC_ACC_DOWN_MAX", 3.0, REAL32, 1.0, 15.0, "m/s^2", "max downward accel"),
    ParamSpec("MPC_XY_CRUISE", 5.0, REAL32, 3.0, 20.0, "m/s", "horizontal speed in auto modes"),
    ParamSpec("MPC_TKO_SPEED", 1.5, REAL32, 1.0, 5.0, "m/s", "takeoff climb speed"),
    ParamSpec("MPC_LAND_SPEED", 0.7, REAL32, 0.6, 4.0, "m/s", "landing descent speed"),
    ParamSpec("MPC_LAND_ALT1", 10.0, REAL32, 0.0, 122.0, "m",
              "below this height the landing slows to MPC_LAND_SPEED"),
    ParamSpec("MPC_XY_P", 0.95, REAL32, 0.0, 2.0, "1/s", "horizontal position gain"),
    ParamSpec("MPC_Z_P", 1.0, REAL32, 0.1, 1.5, "1/s", "vertical position gain"),
    ParamSpec("MPC_XY_VEL_P_ACC", 1.8, REAL32, 1.2, 5.0, "1/s", "horizontal velocity gain"),
    ParamSpec("MPC_Z_VEL_P_ACC", 4.0, REAL32, 2.0, 15.0, "1/s", "vertical velocity gain"),
    ParamSpec("MC_YAWRATE_MAX", 200.0, REAL32, 0.0, 1800.0, "deg/s", "max yaw rate"),
    ParamSpec("MPC_YAWRAUTO_MAX", 45.0, REAL32, 0.0, 360.0, "deg/s",
              "max yaw rate towards a yaw setpoint"),
    ParamSpec("RTL_RETURN_ALT", 60.0, REAL32, 0.0, 150.0, "m", "RTL climbs to this height"),
)


class ParameterTable:
    """The live values of one vehicle's parameters, in PX4's order (index = position)."""

    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self._specs = {spec.name: spec for spec in PARAM_SPECS}
        self._names = [spec.name for spec in PARAM_SPECS]
        self._values = {spec.name: float(spec.default) for spec in PARAM_SPECS}
        self.version = 0  # raised by every change: what derives from the values may cache
        for name, value in (overrides or {}).items():
            if not self.set(name, float(value)):
                raise ValueError(f"{name}: unknown parameter or value {value!r} out of range")

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._values

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def names(self) -> Iterator[str]:
        return iter(self._names)

    def spec(self, name: str) -> ParamSpec:
        return self._specs[name]

    def index(self, name: str) -> int:
        return self._names.index(name)

    def name_at(self, index: int) -> str | None:
        return self._names[index] if 0 <= index < len(self._names) else None

    def set(self, name: str, value: float) -> bool:
        """Set a value; False (and no change) for an unknown name, a non-finite value or
        a value out of the parameter's range. INT32 values are rounded."""
        spec = self._specs.get(name)
        if spec is None or not math.isfinite(value):
            return False
        if not spec.minimum <= value <= spec.maximum:
            return False
        self._values[name] = float(round(value)) if spec.kind == INT32 else float(value)
        self.version += 1
        return True

    def encode(self, name: str) -> float:
        """The value as PARAM_VALUE.param_value carries it (bytewise for INT32)."""
        spec = self._specs[name]
        if spec.kind == INT32:
            return float(struct.unpack("<f", struct.pack("<i", int(self._values[name])))[0])
        return self._values[name]

    def decode(self, name: str, wire_value: float, wire_kind: int) -> float:
        """The number a PARAM_SET's param_value means, by the type the sender gave."""
        if wire_kind in (INT32, mavlink.MAV_PARAM_TYPE_UINT32, mavlink.MAV_PARAM_TYPE_INT16,
                         mavlink.MAV_PARAM_TYPE_UINT16, mavlink.MAV_PARAM_TYPE_INT8,
                         mavlink.MAV_PARAM_TYPE_UINT8):
            raw = struct.pack("<f", wire_value)
            return float(struct.unpack("<i", raw)[0])
        return float(wire_value)
