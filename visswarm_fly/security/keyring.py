"""The swarm's keyring: who may sign, checked against the CA, with revocations applied.

A `Keyring` maps node names (`ground`, `agent-<id>`) to their Ed25519 public keys. It is
built ONCE from the node's local key directory (`load_keyring`): every certificate must
be signed by `ca.pem`, name the node its file is named for, and be valid at load time.
Nothing received over the network can add a key; the one thing that may change it later
is a newer revocation list signed by the CA (`Keyring.with_revocation_list`), and that
can only take keys away. A mission hand-out never touches it.

Revocation is an X.509 CRL (`revoked.crl`, PEM) signed by the CA and numbered
(CRLNumber): `revoke(...)` adds the current certificates of the given nodes to it. A node
is revoked when its certificate's serial number is listed; a re-issued certificate (new
key, new serial: `keys add` after `keys revoke`) is trusted again. In flight the ground
station hands the list out (fadar/revocations.py); a node takes a received list only if
the CA signed it and its number is higher than the one it holds.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from visswarm_fly.errors import InputError
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.keydir import (
    KeyDir,
    common_name,
    load_certificate,
    load_private_key,
)


@dataclass(frozen=True)
class Revocations:
    """A verified revocation list: its CRLNumber and the revoked serial numbers."""

    number: int = -1  # -1: none yet
    serials: frozenset[int] = frozenset()


@dataclass(frozen=True)
class Keyring:
    """Trusted signers. `keys`: name -> public key of every node (revoked ones included,
    so that their messages are counted `revoked`, not `unknown_signer`)."""

    ca: x509.Certificate
    keys: Mapping[str, Ed25519PublicKey]
    serials: Mapping[str, int]  # name -> serial number of its certificate
    revocations: Revocations = field(default_factory=Revocations)

    @property
    def revoked(self) -> frozenset[str]:
        return frozenset(n for n, s in self.serials.items() if s in self.revocations.serials)

    def signer_key(self, name: str) -> Ed25519PublicKey:
        """The key of signer `name`; MessageError `unknown_signer` or `revoked`."""
        key = self.keys.get(name)
        if key is None:
            raise MessageError("unknown_signer", f"{name[:40]!r} is not in the keyring")
        if self.serials[name] in self.revocations.serials:
            raise MessageError("revoked", f"{name} is revoked")
        return key

    def with_revocation_list(self, crl: bytes) -> Keyring:
        """This keyring with a received revocation list applied (DER or PEM, e.g. handed
        out by the ground station), if it is the CA's and NEWER than the one it has (a
        higher CRL number). The union of old and new revocations is kept: a list can never
        un-revoke, and an older or equal one changes nothing (`newer_revocations`).
        MessageError `undecodable` / `bad_signature` / `invalid` (`read_revocation_list`)."""
        revocations = read_revocation_list(crl, self.ca)
        if not newer_revocations(self.revocations, revocations):
            return self
        merged = Revocations(revocations.number, revocations.serials | self.revocations.serials)
        return Keyring(self.ca, self.keys, self.serials, merged)

    def names_of(self, serials: frozenset[int]) -> frozenset[str]:
        """The nodes whose certificates have these serial numbers."""
        return frozenset(n for n, s in self.serials.items() if s in serials)


MAX_CRL_BYTES = 256 * 1024  # 255 agents' serials are ~10 kB


def newer_revocations(current: Revocations, received: Revocations) -> bool:
    """The CRL-number rule: a received list is taken only if its number is higher than the
    one held (never roll back; the same list handed out again changes nothing)."""
    return received.number > current.number


def read_revocation_list(data: bytes, ca: x509.Certificate) -> Revocations:
    """The revocations of a CRL (PEM or DER) after checking that the swarm CA signed it.

    MessageError `undecodable` (not a CRL, or larger than MAX_CRL_BYTES), `bad_signature`
    (not signed by the CA's key, e.g. by a node's key, or another issuer), `invalid` (no
    CRL number)."""
    if len(data) > MAX_CRL_BYTES:
        raise MessageError("undecodable", f"revocation list of {len(data)} bytes")
    try:
        if data.lstrip().startswith(b"-----BEGIN"):
            crl = x509.load_pem_x509_crl(data)
        else:
            crl = x509.load_der_x509_crl(data)
    except ValueError as error:
        raise MessageError("undecodable", f"not a revocation list ({str(error)[:60]})") from None
    if crl.issuer != ca.subject or not crl.is_signature_valid(ca.public_key()):  # type: ignore[arg-type]
        raise MessageError("bad_signature", "not signed by the swarm CA")
    try:
        number = crl.extensions.get_extension_for_class(x509.CRLNumber).value.crl_number
    except x509.ExtensionNotFound:
        raise MessageError("invalid", "no CRL number") from None
    return Revocations(number, frozenset(r.serial_number for r in crl))


def parse_revocation_list(crl_pem: bytes, ca: x509.Certificate, where: str) -> Revocations:
    """`read_revocation_list` of a file: InputError "WHERE: PROBLEM" instead."""
    try:
        return read_revocation_list(crl_pem, ca)
    except MessageError as error:
        raise InputError(f"{where}: {error.detail}") from None


def _check_issued(
    cert: x509.Certificate, ca: x509.Certificate, where: str, now: dt.datetime
) -> None:
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise InputError(f"{where}: not issued by the swarm CA in ca.pem") from None
    if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
        raise InputError(
            f"{where}: valid {cert.not_valid_before_utc:%Y-%m-%d} to"
            f" {cert.not_valid_after_utc:%Y-%m-%d}, not now"
        )


def load_keyring(keydir: KeyDir, now: dt.datetime) -> Keyring:
    """Every node certificate of `keydir` checked against its `ca.pem`, plus `revoked.crl`.

    InputError (one line, naming the file) for a certificate the CA did not issue, one
    whose common name is not its file name, one not valid at `now`, or a bad CRL.
    """
    ca = load_certificate(keydir.ca_cert)
    _check_issued(ca, ca, str(keydir.ca_cert), now)
    keys: dict[str, Ed25519PublicKey] = {}
    serials: dict[str, int] = {}
    for node in keydir.nodes():
        path = keydir.cert(node)
        cert = load_certificate(path)
        _check_issued(cert, ca, str(path), now)
        if common_name(cert) != node:
            raise InputError(f"{path}: common name {common_name(cert)!r} is not {node!r}")
        public = cert.public_key()
        if not isinstance(public, Ed25519PublicKey):
            raise InputError(f"{path}: not an Ed25519 certificate")
        keys[node] = public
        serials[node] = cert.serial_number
    revocations = Revocations()
    if keydir.revocation_list.exists():
        revocations = parse_revocation_list(
            keydir.revocation_list.read_bytes(), ca, str(keydir.revocation_list)
        )
    return Keyring(ca, keys, serials, revocations)


def revoke(keydir: KeyDir, nodes: Sequence[str], now: dt.datetime) -> Revocations:
    """Add the current certificates of `nodes` to `revoked.crl` (re-signed by `ca.key`, next
    CRL number); returns the new list. InputError for a node without a certificate."""
    ca_key = load_private_key(keydir.ca_key)
    keyring = load_keyring(keydir, now)
    for node in nodes:
        if node not in keyring.serials:
            raise InputError(f"{keydir.cert(node)}: no certificate for {node} to revoke")
    builder = (
        x509.CertificateRevocationListBuilder()
        .issuer_name(keyring.ca.subject)
        .last_update(now)
        .next_update(now + dt.timedelta(days=365))
        .add_extension(x509.CRLNumber(keyring.revocations.number + 1), critical=False)
    )
    serials = set(keyring.revocations.serials) | {keyring.serials[n] for n in nodes}
    for serial in sorted(serials):
        builder = builder.add_revoked_certificate(
            x509.RevokedCertificateBuilder().serial_number(serial).revocation_date(now).build()
        )
    crl = builder.sign(ca_key, None)
    keydir.revocation_list.write_bytes(crl.public_bytes(serialization.Encoding.PEM))
    keydir.revocation_list.chmod(0o644)
    return Revocations(keyring.revocations.number + 1, frozenset(serials))
