"""What a receiver lets in from Zenoh, decided in Zenoh's callback thread before any
signature check or decoding: a size cap per kind of key, token buckets per key and per
claimed signer. Pure decisions (time passed in, monotonic s); `fadar/handover.py` is the
imperative shell that applies them to each sample and bounds the queue to the loop.

Why: checking a message (the Ed25519 verification, the JSON decoding, the table) runs
on the event loop that flies the vehicle. Were every key to take up to 256 kB (a pose
padded with whitespace is still a valid pose), at any rate, into an unbounded queue, one
compromised node putting ~9 000 small poses a second would saturate every receiver, and a
status flood would delay the ground station's heartbeats until every agent's
ground-silence failsafe held the swarm. So, in this order, each costing a few
microseconds and no allocation of the payload:

1. size (`too_large`): the received bytes (envelope included) above the cap of the key's
   kind; checked on the sample's length, before its payload is even copied;
2. rate per key (`rate_limited`): a token bucket per Zenoh key (keys that name no valid
   id share one bucket per kind, so made-up keys buy no fresh buckets);
3. rate per signer (`rate_limited`, secure mode): a token bucket per signer the envelope
   CLAIMS (read from its header, unverified), counted only when the claim is the signer
   the key demands (`security.node.signer_for`): any other claim is refused by the codec
   as `wrong_signer` before any signature is checked, and must not drain the bucket of
   the node it names (agent-3 claiming `ground` on its own pose key would otherwise
   starve the ground's heartbeats at every receiver).

`REASONS` are the new drop reasons, counted with the decoders' (`messages.REASONS`) in
the same `dropped` counters (the agents' statuses `pose.<reason>`, `cmd.<reason>`,
`crl.<reason>`; the station's record). Plain mode (`--insecure`) gets 1 and 2 (keyed by
the Zenoh key; without signatures a flood on a key is anyone's).

The limits, from the real traffic with generous margins (a legitimate node is never
limited; bursts allowed). Sizes are what arrives: the payload plus its envelope (at most
`ENVELOPE_OVERHEAD` bytes: a 32-character signer).

    kind      cap        per key: rate, burst       the traffic
    pose      1 KiB      100/s, 50                  `observation.fadar.rate` 1..30 Hz (10
                                                    default): 3.3x the fastest, 1.7 s of it
                                                    at once; the widest pose 245 B + 125 B
    status    32 KiB     20/s, 20                   2 Hz (`AgentOptions.status_hz`) plus one
                                                    per command answered: 10x; the widest
                                                    status (255 agents' ages, every text at
                                                    its longest) 15.6 kB, 24 agents' ~1.7 kB
    cmd       4 KiB      20/s, 40                   cmd/<id>, cmd/all: heartbeats 2 Hz, the
                                                    steps' commands and their retries, the
                                                    one-shot commands; the widest ~220 B
    mission   256 kB+    5/s, 10                    the hand-out (a whole mission file: the
                                                    decoders' own limit) at 1 Hz: 5x
    crl       256 kB     5/s, 10                    the revocation list, 1 Hz: 5x
    (other)   4 KiB      20/s, 20                   any other key a subscription matches

    signer    per claimed signer: rate, burst
    agent-K   120/s, 70  its pose and status keys together
    ground    45/s, 90   cmd/<id>, cmd/all and mission together (as an agent hears them)
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from dataclasses import dataclass

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.envelope_shape import (
    GROUND,
    MAGIC,
    MAX_CRL_BYTES,
    MAX_ENVELOPE_BYTES,
    MAX_SIGNER,
    SIGNATURE_BYTES,
    TAIL_BYTES,
)

TOO_LARGE = "too_large"  # more bytes than the cap of its key's kind
RATE_LIMITED = "rate_limited"  # beyond its key's or its claimed signer's token bucket
QUEUE_FULL = "queue_full"  # the hand-over to the loop was full (the loop is behind)
REASONS = (TOO_LARGE, RATE_LIMITED, QUEUE_FULL)

ENVELOPE_OVERHEAD = len(MAGIC) + 1 + MAX_SIGNER + TAIL_BYTES + SIGNATURE_BYTES  # bytes


@dataclass(frozen=True)
class Limit:
    """What one kind of key (or one signer) may send: at most `max_bytes` a message
    (envelope included), `rate` messages a second sustained, `burst` at once."""

    max_bytes: int
    rate: float  # messages / s
    burst: float  # messages


LIMITS: Mapping[str, Limit] = {
    "pose": Limit(1024, 100.0, 50.0),
    "status": Limit(32 * 1024, 20.0, 20.0),
    "cmd": Limit(4 * 1024, 20.0, 40.0),
    "mission": Limit(MAX_ENVELOPE_BYTES, 5.0, 10.0),
    "crl": Limit(MAX_CRL_BYTES, 5.0, 10.0),
    "other": Limit(4 * 1024, 20.0, 20.0),
}
SIGNER_LIMITS: Mapping[str, Limit] = {  # "agent": every agent-K; max_bytes unused
    "agent": Limit(0, 120.0, 70.0),
    GROUND: Limit(0, 45.0, 90.0),
}
# Items a receiver's hand-over to its loop holds (fadar/handover.py): only a loop that is
# behind fills one (the buckets bound what comes in), and then a few seconds of the real
# traffic wait; beyond, the newest is refused (`queue_full`).
POSE_QUEUE = 1024  # 24 peers at 30 Hz for 1.4 s (the agent's and the station's poses)
COMMAND_QUEUE = 256  # as CommandChannel's own queue of accepted commands
STATUS_QUEUE = 256  # the station: 24 agents at 2 Hz for 5 s
CRL_QUEUE = 8  # one list a second
_IDS = frozenset(str(k) for k in range(1, 256))
_MAX_BUCKETS = 4096  # per gate: more only from keys no real swarm has (then start afresh)


def kind_of(key: str) -> str:
    """The kind of a swarm key: `pose`, `status`, `cmd`, `mission`, `crl`, or `other`."""
    parts = key.split("/")
    kind = parts[2] if len(parts) >= 3 else ""
    return kind if kind in LIMITS else "other"


def bucket_key(key: str) -> str:
    """The per-key bucket of `key`: the key itself when it names a valid id (1..255, or
    `all` on cmd) or is a one-chunk key (mission, crl), else one shared per kind."""
    parts = key.split("/")
    if len(parts) == 3:
        return key
    if len(parts) == 4 and (parts[3] in _IDS or (parts[2] == "cmd" and parts[3] == keys.ALL)):
        return key
    return f"?/{kind_of(key)}"


def expected_signer(key: str) -> str | None:
    """The node that must sign a message on `key` (the twin of security.node.signer_for:
    pose/K and status/K `agent-K`; cmd/..., mission `ground`); None for any other key."""
    parts = key.split("/")
    if len(parts) == 4 and parts[2] in ("pose", "status") and parts[3] in _IDS:
        return f"agent-{parts[3]}"
    if (len(parts) == 4 and parts[2] == "cmd") or (len(parts) == 3 and parts[2] == "mission"):
        return GROUND
    return None


def claimed_signer(data: bytes) -> str | None:
    """The signer an envelope's header names (NOT verified: security/envelope.py's
    layout), or None when `data` is no envelope."""
    if len(data) < 5 or data[:4] != MAGIC or not 1 <= data[4] <= MAX_SIGNER:
        return None
    return data[5 : 5 + data[4]].decode("ascii", errors="replace")


def signer_limit(signer: str) -> Limit | None:
    """The bucket of a signer (`agent-K` share one shape), None for an unknown name."""
    return SIGNER_LIMITS.get("agent" if signer.startswith("agent-") else signer)


def size_refusal(key: str, size: int) -> str | None:
    """`too_large` when `size` bytes exceed the cap of `key`'s kind, else None."""
    return TOO_LARGE if size > LIMITS[kind_of(key)].max_bytes else None


class TokenBucket:
    """`rate` tokens a second up to `burst`; each message takes one (times in s)."""

    __slots__ = ("burst", "rate", "stamp", "tokens")

    def __init__(self, rate: float, burst: float, now: float) -> None:
        self.rate = rate
        self.burst = burst
        self.tokens = burst  # a fresh bucket is full
        self.stamp = now

    def take(self, now: float) -> bool:
        """Whether a message at `now` fits (a token is taken); a clock that goes back
        refills nothing."""
        if now > self.stamp:
            self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
            self.stamp = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class IntakeGate:
    """One receiver's buckets (shared by its subscribers: each may call from its own
    Zenoh thread, hence the lock). `secure`: envelopes are expected (signer buckets)."""

    def __init__(self, secure: bool) -> None:
        self.secure = secure
        self._keys: dict[str, TokenBucket] = {}
        self._signers: dict[str, TokenBucket] = {}
        self._lock = threading.Lock()

    def rate_refusal(self, key: str, data: bytes, now: float) -> str | None:
        """`rate_limited` when the message at `now` (monotonic s) is beyond its key's
        bucket or (secure mode, a claim of the signer the key demands) its signer's."""
        name = bucket_key(key)
        signer = claimed_signer(data) if self.secure else None
        if signer is not None and signer != expected_signer(key):
            signer = None  # a claim the codec refuses unverified: nobody else's bucket
        with self._lock:
            if not _bucket(self._keys, name, LIMITS[kind_of(key)], now).take(now):
                return RATE_LIMITED
            limit = signer_limit(signer) if signer is not None else None
            if signer is None or limit is None:
                return None
            if not _bucket(self._signers, signer, limit, now).take(now):
                return RATE_LIMITED
        return None


def _bucket(buckets: dict[str, TokenBucket], name: str, limit: Limit, now: float) -> TokenBucket:
    bucket = buckets.get(name)
    if bucket is None:
        if len(buckets) >= _MAX_BUCKETS:
            buckets.clear()
        bucket = buckets[name] = TokenBucket(limit.rate, limit.burst, now)
    return bucket


def zenoh_size_limits(swarm: str, factor: int = 4) -> list[dict[str, object]]:
    """The generated Zenoh config's `low_pass_filter` (ingress puts), the outer wall
    around these caps: `factor` times each kind's cap (at most the decoders' limit, the
    mission's), so that a message that large never reaches Python at all (no callback,
    no copy, no reassembly beyond it), while a near miss (a padded message) still reaches
    the intake and is counted `too_large` (Zenoh's own drops are counted nowhere we see)."""
    prefix = f"{keys.ROOT}/{keys.check_swarm(swarm)}"
    exprs = {
        "pose": keys.pose_all(swarm),
        "status": keys.status_all(swarm),
        "cmd": f"{prefix}/cmd/*",
        "mission": keys.mission_key(swarm),
        "crl": keys.crl_key(swarm),
        "other": f"{prefix}/**",  # Zenoh takes the smallest limit of every match
    }
    limits = []
    for kind, expr in exprs.items():
        size = MAX_ENVELOPE_BYTES if kind == "other" else factor * LIMITS[kind].max_bytes
        limits.append(
            {
                "id": f"size-{kind}",
                "flows": ["ingress"],
                "messages": ["put"],
                "key_exprs": [expr],
                "size_limit": min(size, MAX_ENVELOPE_BYTES),
            }
        )
    return limits
