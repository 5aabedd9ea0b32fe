"""The lifecycle's view of a ground-station order (`visswarm_fly.orders`): its `Request`.

One mapping for the onboard agent (`agent.command_intake`) and the simulator
(`sim.agents`), so both ask their lifecycle the same thing. Positions and directions stay
local ENU (m; a direction a unit vector), as floats; altitudes m, speeds m/s.
"""

from __future__ import annotations

from visswarm_fly.decisions.lifecycle import Request
from visswarm_fly.orders import Direction, Goto, Order, Speed, Swarm, Takeoff, Target, Vec3


def _floats(v: Vec3) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def request_of(order: Order, unsafe: str = "") -> Request:
    """The lifecycle's request for `order` (`unsafe`: why its facts make it unsafe now,
    "" when they do not; `Request.unsafe`)."""
    match order:
        case Takeoff(altitude=altitude):
            return Request(order.kind, altitude=altitude, unsafe=unsafe)
        case Goto(position=position):
            return Request(order.kind, position=_floats(position), unsafe=unsafe)
        case Target(position=position, here=here):
            point = None if position is None else _floats(position)
            return Request(order.kind, position=point, here=here, unsafe=unsafe)
        case Direction(direction=direction):
            return Request(order.kind, direction=_floats(direction), unsafe=unsafe)
        case Swarm(on=on):
            return Request(order.kind, on=on, unsafe=unsafe)
        case Speed(on=on, speed=speed):
            return Request(order.kind, on=on, speed_target=speed, unsafe=unsafe)
    return Request(order.kind, unsafe=unsafe)


__all__ = ["request_of"]
