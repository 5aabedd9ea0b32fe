"""The signed envelope's outer shape, as far as the transport looks at it unread.

The intake (fadar/intake.py) drops oversized and flooding messages before any signature is
checked, and for that needs only the envelope's header and bounds; security/envelope.py
builds and checks envelopes of exactly this shape (and signs them). Sizes in bytes.

    MAGIC (4) | signer length n (1) | signer (n <= MAX_SIGNER) | boot id, seq, stamp
    (TAIL_BYTES) | payload (<= MAX_MESSAGE_BYTES) | Ed25519 signature (SIGNATURE_BYTES)
"""

from __future__ import annotations

from visswarm_fly.fadar.messages import MAX_MESSAGE_BYTES

MAGIC = b"VSE1"
MAX_SIGNER = 32  # bytes of a signer's name
TAIL_BYTES = 24  # boot id (8), sequence number (8), stamp (8)
SIGNATURE_BYTES = 64
MAX_ENVELOPE_BYTES = MAX_MESSAGE_BYTES + len(MAGIC) + 1 + MAX_SIGNER + TAIL_BYTES + SIGNATURE_BYTES
MAX_CRL_BYTES = 256 * 1024  # a revocation list (DER or PEM): 255 agents' serials are ~10 kB
GROUND = "ground"  # the ground station's signer (and certificate) name
