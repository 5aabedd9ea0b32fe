"""The in-memory network of a rehearsal, under the project's own FADAR exchange: poses
arrive after the link's delay, liveliness tokens come and go, cuts and lapsed leases."""

from __future__ import annotations

import asyncio

from visswarm_fly.fadar.exchange import FadarExchange
from visswarm_fly.fadar.messages import Pose
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.schema import Origin
from visswarm_fly.rehearsal.bus import LEASE_S, Bus, LinkModel, key_matches
from visswarm_fly.rehearsal.virtual_loop import World

ORIGIN = Origin()


def test_key_expressions() -> None:
    assert key_matches("visswarm/s/pose/*", "visswarm/s/pose/3")
    assert not key_matches("visswarm/s/pose/*", "visswarm/s/pose/3/x")
    assert key_matches("visswarm/**", "visswarm/s/pose/3")
    assert key_matches("visswarm/s/**", "visswarm/s")
    assert not key_matches("visswarm/s/cmd/all", "visswarm/s/cmd/1")


def _pose(agent: int, seq: int, stamp: float) -> Pose:
    return Pose(id=agent, seq=seq, stamp=stamp, lat=ORIGIN.lat, lon=ORIGIN.lon,
                alt=ORIGIN.alt + 10.0, vel_ned=(0.0, 0.0, 0.0))


def test_poses_and_tokens_between_two_agents() -> None:
    world = World()
    bus = Bus(world, seed=1)
    bus.default_link = LinkModel(delay=0.05)
    clock = world.clock
    loops = {k: world.node(f"agent-{k}") for k in (1, 2)}
    tables = {k: NeighbourTable(ORIGIN, (1, 2), k) for k in (1, 2)}
    sessions = {k: bus.session(f"agent-{k}", loops[k]) for k in (1, 2)}
    exchanges = {k: FadarExchange(sessions[k], "s", k, tables[k], loops[k], clock.monotonic,
                                  clock.time) for k in (1, 2)}

    async def main() -> dict[str, object]:
        seen: dict[str, object] = {}
        for e in exchanges.values():
            e.start()
        await asyncio.sleep(0.0)
        exchanges[1].publish(_pose(1, 1, clock.time()))
        await asyncio.sleep(0.04)
        seen["before the delay"] = [n.id for n in tables[2].current(clock.monotonic())]
        await asyncio.sleep(0.02)
        seen["after it"] = [n.id for n in tables[2].current(clock.monotonic())]
        seen["own pose back"] = [n.id for n in tables[1].current(clock.monotonic())]
        bus.cut("agent-1", "agent-2")
        exchanges[1].publish(_pose(1, 2, clock.time()))
        await asyncio.sleep(0.1)
        seen["through a cut"] = tables[2].latest(1).seq  # type: ignore[union-attr]
        bus.mend("agent-1", "agent-2")
        sessions[1].close()  # the process is gone: its token with it
        await asyncio.sleep(0.001)
        seen["after close"] = tables[2].latest(1)
        return seen

    try:
        seen = world.run_until_complete(loops[1], main())
    finally:
        world.close()
    assert seen["before the delay"] == [] and seen["after it"] == [1]
    assert seen["own pose back"] == []
    assert seen["through a cut"] == 1
    assert seen["after close"] is None  # the liveliness token's DELETE forgot agent 1


def test_a_token_lapses_only_after_the_lease_and_returns_with_the_link() -> None:
    world = World()
    bus = Bus(world)
    loop = world.node("a")
    a, b = bus.session("a", loop), bus.session("b", loop)
    told: list[tuple[float, str]] = []

    async def main() -> None:
        a.liveliness().declare_token("visswarm/s/alive/1")
        b.liveliness().declare_subscriber(
            "visswarm/s/alive/*", lambda s: told.append((loop.time(), str(s.kind))), history=True)
        await asyncio.sleep(1.0)
        bus.down("a")  # frozen: its sockets stay open until the lease runs out
        await asyncio.sleep(LEASE_S + 1.0)
        assert b.liveliness().get("visswarm/s/alive/1") == []
        bus.up("a")
        await asyncio.sleep(1.0)

    try:
        world.run_until_complete(loop, main())
    finally:
        world.close()
    assert [(round(t, 3), kind) for t, kind in told] == [
        (0.0, "SampleKind.PUT"), (1.0 + LEASE_S, "SampleKind.DELETE"),
        (2.0 + LEASE_S, "SampleKind.PUT")]
