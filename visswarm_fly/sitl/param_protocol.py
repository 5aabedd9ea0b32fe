"""PX4's parameter protocol on one vehicle: PARAM_REQUEST_LIST, PARAM_REQUEST_READ and
PARAM_SET, each answered with PARAM_VALUE (the value in force after a set).

A name the table does not hold, or a value it refuses, is dropped and counted like any
other bad input (`sitl.vehicle.Vehicle.drop`).
"""

from __future__ import annotations

from collections import Counter
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.params import ParameterTable


class ParamContext(Protocol):
    """What the parameter protocol reaches of its vehicle (`sitl.vehicle.Vehicle`)."""

    params: ParameterTable
    stats: Counter[str]
    mav: mavlink.MAVLink

    def send(self, msg: mavlink.MAVLink_message) -> None: ...
    def drop(self, kind: str, detail: str = "", key: str | None = None) -> None: ...


def param_name(value: object) -> str:
    """A MAVLink param_id as text: bytes decoded as ASCII, cut at the first NUL."""
    if isinstance(value, bytes | bytearray):
        value = value.decode("ascii", errors="replace")
    return str(value).split("\x00", 1)[0]


class ParameterProtocol:
    """The parameter messages of one vehicle (`vehicle`), on its parameter table."""

    def __init__(self, vehicle: ParamContext) -> None:
        self.vehicle = vehicle

    def request_list(self, msg: mavlink.MAVLink_param_request_list_message) -> None:
        for name in self.vehicle.params.names():
            self.send_param(name)

    def request_read(self, msg: mavlink.MAVLink_param_request_read_message) -> None:
        params = self.vehicle.params
        index = int(msg.param_index)
        name = params.name_at(index) if index >= 0 else param_name(msg.param_id)
        if name is None or name not in params:
            self.vehicle.drop("param_unknown", f"{msg.param_id!r} / {index}")
            return
        self.send_param(name)

    def set(self, msg: mavlink.MAVLink_param_set_message) -> None:
        v = self.vehicle
        name = param_name(msg.param_id)
        if name not in v.params:
            v.drop("param_unknown", name)
            return
        value = v.params.decode(name, float(msg.param_value), int(msg.param_type))
        if not v.params.set(name, value):
            v.drop("param_rejected", f"{name} = {value}")
        else:
            v.stats["param_set"] += 1
        self.send_param(name)  # PX4 answers with the value now in force

    def send_param(self, name: str) -> None:
        """One PARAM_VALUE of `name`: its value, type, the table's size and its index."""
        params = self.vehicle.params
        spec = params.spec(name)
        self.vehicle.send(self.vehicle.mav.param_value_encode(
            name.encode("ascii"), params.encode(name), spec.kind, len(params),
            params.index(name)))
