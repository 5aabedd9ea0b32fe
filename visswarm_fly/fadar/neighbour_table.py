"""The neighbour table: the latest pose of every other agent, in local ENU, with its age.

Pure logic (no Zenoh, no clocks): every call passes the receive time `now` (monotonic s)
and, where stamps are checked, the wall time `wall` (unix s). A pose is accepted only if
it decodes and validates (`message_decoding.decode_pose`), its key names the same id as its body,
the id is one of the mission's agents, it is not our own id (then another process flies
with our id: `duplicate_id`), its sequence number is newer than the last one seen from
that agent, and its stamp is not older than `max_stamp_age` against our wall clock.
`positions()` (the controller's input) holds only peers whose pose says they are airborne
and not climbing or landing (`messages.DRAWN_STATES`).
Everything else is dropped and counted in `dropped[reason]`; it never reaches `current()`.

A peer is forgotten when its last pose was received more than `peer_timeout` ago or when
its liveliness token goes away; forgetting also clears its last sequence number, so a
restarted agent (whose sequence starts again at 0) is accepted again. A peer that falls
silent so while drawn (its agent killed, frozen or cut off, its vehicle still in the air:
the autopilot's offboard-loss failsafe holds it where it was) is still drawn where it was
last heard, not moving, until `silent_hold` s after its last pose or until it is heard
again (`silent`; 0 turns this off): a camera would still see it there. In secure mode each
pose also carries its `origin` (the signer and boot of its envelope, fadar/codec.py): a
pose from a new boot of the agent starts its sequence afresh at once. Two boots speaking
for one id at the same time are its key in use twice (`speakers`, fadar/speakers.py): every
position heard for that id is then drawn, each speaker's latest (a phantom is safer to
avoid than a real drone is to ignore), until it is no longer compromised.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.geodesy import point_to_enu
from visswarm_fly.fadar.message_decoding import decode_pose
from visswarm_fly.fadar.messages import DRAWN_STATES, MessageError, Pose
from visswarm_fly.fadar.speakers import SpeakerWatch
from visswarm_fly.mission.schema import Origin

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Neighbour:
    """The latest pose of one peer, in local ENU about the mission origin."""

    id: int
    seq: int
    position: Vec3  # m, ENU
    velocity: Vec3  # m/s, ENU
    stamp: float  # the sender's unix time of the pose, s
    received: float  # our monotonic receive time, s
    fix_type: int
    state: str = "swarm"  # the sender's lifecycle state (messages.FLIGHT_STATES)
    # The velocity (m/s, ENU) and stamp (unix s) of the pose before this one from the same
    # boot of the peer (-inf: none), for its acceleration (`compensation.acceleration`).
    previous_velocity: Vec3 = (0.0, 0.0, 0.0)
    previous_stamp: float = -math.inf

    @property
    def drawn(self) -> bool:
        """Whether the controller sees it: airborne and not climbing or landing."""
        return self.state in DRAWN_STATES


class NeighbourTable:
    """Latest pose per peer; `own_id` None for a listener that is not an agent (the ground)."""

    def __init__(
        self,
        origin: Origin,
        known_ids: Iterable[int],
        own_id: int | None = None,
        peer_timeout: float = 0.5,
        max_stamp_age: float | None = 5.0,
        silent_hold: float = 0.0,
    ) -> None:
        self.origin = origin
        self.known_ids = frozenset(known_ids)
        self.own_id = own_id
        self.peer_timeout = peer_timeout
        self.max_stamp_age = max_stamp_age
        self.silent_hold = silent_hold  # s after its last pose a silent drawn peer is drawn
        self.dropped: Counter[str] = Counter()
        self.accepted = 0
        self._latest: dict[int, Neighbour] = {}
        self._silent: dict[int, Neighbour] = {}  # id -> last pose of a peer fallen silent
        self._last_seq: dict[int, tuple[bytes, int]] = {}  # id -> (origin, seq)
        self.alive: set[int] = set()
        self.speakers = SpeakerWatch()
        # id -> origin -> latest pose, for ids whose key is in use twice (`speakers`)
        self._speakers: dict[int, dict[bytes, Neighbour]] = {}

    # ------------------------------------------------------------------ input

    def offer_payload(
        self,
        key: str,
        payload: bytes,
        now: float,
        wall: float,
        swarm: str | None = None,
        origin: bytes = b"",
    ) -> Neighbour | None:
        """Decode, validate and store one received pose; None (and counted) if it was dropped.
        `origin`: the sender's boot as the codec authenticated it (b"": plain)."""
        try:
            key_id = keys.id_from_key(key, "pose", swarm)
            pose = decode_pose(payload)
            if pose.id != key_id:
                raise MessageError("invalid", f"pose id {pose.id} on key of {key_id}")
            return self.offer(pose, now, wall, origin)
        except MessageError as error:
            self.dropped[error.reason] += 1
            return None
        except ValueError:  # a key that is not pose/<id>
            self.dropped["invalid"] += 1
            return None

    def offer(self, pose: Pose, now: float, wall: float, origin: bytes = b"") -> Neighbour:
        """Store a decoded pose; raises MessageError (not counted) if it must be dropped."""
        if pose.id == self.own_id:
            raise MessageError("duplicate_id", f"a pose with our own id {pose.id}")
        if pose.id not in self.known_ids:
            raise MessageError("unknown_id", f"id {pose.id} is not in the mission")
        last = self._last_seq.get(pose.id)
        if last is not None and last[0] == origin and pose.seq <= last[1]:
            raise MessageError("out_of_order", f"seq {pose.seq} after {last[1]}")
        if self.max_stamp_age is not None and wall - pose.stamp > self.max_stamp_age:
            raise MessageError("stale", f"pose {wall - pose.stamp:.1f} s old")
        enu = point_to_enu(pose.lat, pose.lon, pose.alt, self.origin)
        north, east, down = pose.vel_ned
        vel = (east, north, -down)  # NED -> ENU
        previous = self._latest.get(pose.id)
        if previous is None or last is None or last[0] != origin:
            previous = None  # a first pose, or the first of a new boot of the peer
        neighbour = Neighbour(
            id=pose.id,
            seq=pose.seq,
            position=enu,
            velocity=vel,
            stamp=pose.stamp,
            received=now,
            fix_type=pose.fix_type,
            state=pose.state,
            previous_velocity=previous.velocity if previous else (0.0, 0.0, 0.0),
            previous_stamp=previous.stamp if previous else -math.inf,
        )
        self._last_seq[pose.id] = (origin, pose.seq)
        if origin:  # secure mode: who speaks for this id
            self._note_speaker(neighbour, origin, last[0] if last is not None else None, now)
        self._latest[pose.id] = neighbour
        self._silent.pop(pose.id, None)
        self.accepted += 1
        return neighbour

    def _note_speaker(self, neighbour: Neighbour, origin: bytes, prior_origin: bytes | None,
                      now: float) -> None:
        """Keep each speaker's latest pose while `neighbour`'s id is compromised
        (`prior_origin`: the origin of the pose it replaces as the latest)."""
        agent_id = neighbour.id
        prior = self._latest.get(agent_id)
        speakers = self._speakers.setdefault(agent_id, {})
        if prior is not None and prior_origin is not None and prior_origin != origin:
            speakers[prior_origin] = prior
        speakers[origin] = neighbour
        while len(speakers) > self.speakers.max_origins:
            del speakers[min(speakers, key=lambda o: speakers[o].received)]
        self.speakers.heard(agent_id, origin, neighbour.stamp, now)
        if self.speakers.compromised_since(agent_id, now) is None:
            # one speaker: only the origins' latest poses are kept, for the moment a second
            # one is found (then both are drawn at once)
            for other in [o for o in speakers if o != origin]:
                if now - speakers[other].received > self.peer_timeout:
                    del speakers[other]

    def liveliness(self, agent_id: int, alive: bool) -> None:
        """A liveliness token appeared (True) or went away (False): gone peers are forgotten."""
        if alive:
            self.alive.add(agent_id)
        else:
            self.alive.discard(agent_id)
            self._fall_silent(agent_id)

    def forget(self, agent_id: int) -> None:
        """Nothing of `agent_id` is kept (not even as a silent peer)."""
        self._latest.pop(agent_id, None)
        self._last_seq.pop(agent_id, None)
        self._silent.pop(agent_id, None)
        self._speakers.pop(agent_id, None)
        self.speakers.forget(agent_id)

    def _fall_silent(self, agent_id: int) -> None:
        """`agent_id` is heard no more: forgotten, and kept as silent if it was drawn."""
        last = self._latest.get(agent_id)
        self.forget(agent_id)
        if last is not None and last.drawn and self.silent_hold > 0.0:
            self._silent[agent_id] = last

    def set_known_ids(self, known_ids: Iterable[int]) -> None:
        """A new mission: only its agents are accepted from now on."""
        self.known_ids = frozenset(known_ids)
        for agent_id in {*self._latest, *self._silent}:
            if agent_id not in self.known_ids:
                self.forget(agent_id)

    # ------------------------------------------------------------------ output

    def current(self, now: float) -> list[Neighbour]:
        """Peers heard within `peer_timeout`, by id; older ones are forgotten here. An id
        whose key is in use twice comes once per speaker heard within `peer_timeout`."""
        for agent_id, n in list(self._latest.items()):
            if now - n.received > self.peer_timeout:
                self._fall_silent(agent_id)
        peers: list[Neighbour] = []
        for k in sorted(self._latest):
            latest = self._latest[k]
            peers.append(latest)
            if k in self._speakers and self.speakers.compromised_since(k, now) is not None:
                peers += [n for n in self._speakers[k].values()
                          if n is not latest and now - n.received <= self.peer_timeout]
        return peers

    def silent(self, now: float) -> list[Neighbour]:
        """The peers that fell silent while drawn, within `silent_hold` s of their last pose,
        by id: to be drawn where they were last heard (their poses as they came)."""
        self.current(now)
        for agent_id, n in list(self._silent.items()):
            if now - n.received > self.silent_hold:
                del self._silent[agent_id]
        return [self._silent[k] for k in sorted(self._silent)]

    def positions(self, now: float) -> tuple[tuple[int, ...], NDArray[np.float64]]:
        """(ids, ENU positions (M, 3)) of the current peers in a drawn state (hold, goto,
        swarm, failsafe), and the silent ones where they were last heard: what the controller
        sees (uncompensated). Peers on the ground, taking off or landing are left out, as in
        the simulator."""
        peers = sorted(self.drawn(now) + self.silent(now), key=lambda n: n.id)
        array = np.array([n.position for n in peers], dtype=float).reshape(len(peers), 3)
        return tuple(n.id for n in peers), array

    def drawn(self, now: float) -> list[Neighbour]:
        """The current peers in a drawn state, by id (their poses, for `positions` and for
        the latency compensation, `fadar.compensation`)."""
        return [n for n in self.current(now) if n.drawn]

    def ages(self, now: float) -> dict[int, float]:
        """id -> seconds since its last pose was received (current peers only)."""
        return {n.id: max(0.0, now - n.received) for n in self.current(now)}

    def latest(self, agent_id: int) -> Neighbour | None:
        """The last pose of `agent_id` whatever its age (the ground station's view)."""
        return self._latest.get(agent_id)
