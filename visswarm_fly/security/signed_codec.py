"""The secure codec: every payload sealed in the node's signed envelope, checked on receipt.

The protocol it implements, `reflected` and `note_start` are described in fadar/codec.py;
the envelope itself in security/envelope.py.
"""

from __future__ import annotations

from visswarm_fly.fadar.codec import Opened
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.envelope import origin
from visswarm_fly.security.node import SecureNode


class SignedCodec:
    """Every payload signed with the node's key and checked with its guard."""

    secure = True

    def __init__(self, node: SecureNode) -> None:
        self.node = node
        self.own_origin = node.name.encode("ascii") + node.sealer.boot_id

    def seal(self, payload: bytes, stamp: float, key: str) -> bytes:
        self.note_start(stamp)  # our first message is after our start (if none was noted)
        return self.node.sealer.seal(payload, stamp, key)

    def open(self, key: str, data: bytes, wall: float) -> Opened:
        payload = self.node.guard.open(key, data, wall)
        sender = origin(data)
        if sender == self.own_origin:
            raise MessageError("reflected", f"our own message ({self.node.name}, this boot)")
        return Opened(payload, sender)

    def note_start(self, wall: float) -> None:
        self.node.guard.window.note_start(wall)
