"""The swarm's keyring: who may sign, checked against the CA, with revocations applied.

A `Keyring` maps node names (`ground`, `agent-<id>`) to their Ed25519 public keys. It is
built ONCE from the node's local key directory (`load_keyring`): every certificate must
be signed by `ca.pem` and carry the common name `<node>.<its serial hex>` of the node its
file is named for (keydir.transport_name). Nothing received over the network can add a
key; the one thing that may change it later is a newer revocation list signed by the CA
(`Keyring.with_revocation_list`), and that can only take keys away. A mission hand-out
never touches it.

Validity: the CA must be valid at load. A node certificate's period is kept with its key
and checked on every signer lookup (`signer_key(name, now)`: `expired` outside it), so a
certificate that expires while a node runs is refused from then on; at load, another
node's expired certificate leaves that node out of force (`in_force`: its signatures
refused, the access control without it), and a node whose OWN certificate is not valid
refuses to start (`check_in_force`, in node.load_node and the config generator).

Revocation is an X.509 CRL (`revoked.crl`, PEM) signed by the CA and numbered
(CRLNumber): `revoke(...)` adds the current certificates of the given nodes to it. A node
is revoked when its certificate's serial number is listed; a re-issued certificate (new
key, new serial: `keys add` after `keys revoke`) is trusted again. In flight the ground
station hands the list out (security/revocations.py); a node takes a received list only if
the CA signed it and its number is higher than the one it holds.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from visswarm_fly.errors import InputError
from visswarm_fly.fadar.envelope_shape import MAX_CRL_BYTES
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.keydir import (
    KeyDir,
    common_name,
    load_certificate,
    load_private_key,
    node_of,
    transport_name,
)


@dataclass(frozen=True)
class Revocations:
    """A verified revocation list: its CRLNumber and the revoked serial numbers."""

    number: int = -1  # -1: none yet
    serials: frozenset[int] = frozenset()


@dataclass(frozen=True)
class Validity:
    """A certificate's validity period, unix s (X.509 notBefore and notAfter)."""

    not_before: float
    not_after: float

    def covers(self, now: float) -> bool:
        return self.not_before <= now <= self.not_after

    def text(self) -> str:
        def day(t: float) -> str:
            return f"{dt.datetime.fromtimestamp(t, dt.UTC):%Y-%m-%d %H:%M}"

        return f"valid {day(self.not_before)} to {day(self.not_after)} UTC"


def validity_of(cert: x509.Certificate) -> Validity:
    return Validity(cert.not_valid_before_utc.timestamp(), cert.not_valid_after_utc.timestamp())


@dataclass(frozen=True)
class Keyring:
    """Trusted signers. `keys`: name -> public key of every node (revoked and expired ones
    included, so that their messages are counted `revoked` / `expired`, not
    `unknown_signer`); `serials` and `validity`: of each node's current certificate."""

    ca: x509.Certificate
    keys: Mapping[str, Ed25519PublicKey]
    serials: Mapping[str, int]  # name -> serial number of its certificate
    validity: Mapping[str, Validity]  # name -> its certificate's validity period
    revocations: Revocations = field(default_factory=Revocations)

    @property
    def revoked(self) -> frozenset[str]:
        return frozenset(n for n, s in self.serials.items() if s in self.revocations.serials)

    def signer_key(self, name: str, now: float | None = None) -> Ed25519PublicKey:
        """The key of signer `name` at `now` (unix s; None: the host's clock now);
        MessageError `unknown_signer`, `revoked` or `expired` (its certificate is not
        valid at `now`: a certificate that expires while the node runs is refused from
        then on)."""
        key = self.keys.get(name)
        if key is None:
            raise MessageError("unknown_signer", f"{name[:40]!r} is not in the keyring")
        if self.serials[name] in self.revocations.serials:
            raise MessageError("revoked", f"{name} is revoked")
        validity = self.validity[name]
        if not validity.covers(time.time() if now is None else now):
            raise MessageError("expired", f"{name}'s certificate is {validity.text()}, not now")
        return key

    def in_force(self, now: float) -> tuple[str, ...]:
        """The nodes whose current certificate is in force at `now` (unix s): neither
        revoked nor outside its validity period (in the key directory's order)."""
        revoked = self.revoked
        return tuple(n for n in self.keys if n not in revoked and self.validity[n].covers(now))

    def transport_name(self, node: str) -> str:
        """The common name of `node`'s current certificate (what the access control
        matches): `keydir.transport_name(node, its serial)`."""
        return transport_name(node, self.serials[node])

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
        return dataclasses.replace(self, revocations=merged)

    def names_of(self, serials: frozenset[int]) -> frozenset[str]:
        """The nodes whose certificates have these serial numbers."""
        return frozenset(n for n, s in self.serials.items() if s in serials)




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


def _check_signed(cert: x509.Certificate, ca: x509.Certificate, where: str) -> None:
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise InputError(f"{where}: not issued by the swarm CA in ca.pem") from None


def _check_issued(
    cert: x509.Certificate, ca: x509.Certificate, where: str, now: dt.datetime
) -> None:
    _check_signed(cert, ca, where)
    if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
        raise InputError(
            f"{where}: valid {cert.not_valid_before_utc:%Y-%m-%d} to"
            f" {cert.not_valid_after_utc:%Y-%m-%d}, not now"
        )


def name_problem(cert: x509.Certificate, node: str) -> str | None:
    """Why `cert` cannot be node `node`'s by its common name (None: it is
    `transport_name(node, cert's serial)`)."""
    name = common_name(cert)
    expected = transport_name(node, cert.serial_number)
    if name == expected:
        return None
    try:
        named, serial = node_of(name)
    except ValueError:
        if name == node:  # what certificates carried before they had a name each
            return (
                f"common name {name!r} carries no serial: every certificate of {node} ever"
                f" issued shares it, a revoked one too (re-issue it: `keys revoke`, then"
                f" `keys add`)"
            )
        return f"common name {name!r} is not {expected!r} (NODE.SERIAL)"
    if named != node:
        return f"common name {name!r} is {named}'s certificate, not {node}'s"
    return f"common name {name!r} names serial {serial:x}, not its own {cert.serial_number:x}"


def load_keyring(keydir: KeyDir, now: dt.datetime) -> Keyring:
    """Every node certificate of `keydir` checked against its `ca.pem`, plus `revoked.crl`.

    InputError (one line, naming the file) for a certificate the CA did not issue, one
    whose common name is not `<its file name>.<its serial hex>`, a CA not valid at `now`,
    or a bad CRL. A node certificate outside its validity period is kept, out of force
    (`Keyring.in_force`, `signer_key`); `check_in_force` refuses it as a node's own.
    """
    ca = load_certificate(keydir.ca_cert)
    _check_issued(ca, ca, str(keydir.ca_cert), now)
    keys: dict[str, Ed25519PublicKey] = {}
    serials: dict[str, int] = {}
    validity: dict[str, Validity] = {}
    for node in keydir.nodes():
        path = keydir.cert(node)
        cert = load_certificate(path)
        _check_signed(cert, ca, str(path))
        problem = name_problem(cert, node)
        if problem is not None:
            raise InputError(f"{path}: {problem}")
        public = cert.public_key()
        if not isinstance(public, Ed25519PublicKey):
            raise InputError(f"{path}: not an Ed25519 certificate")
        keys[node] = public
        serials[node] = cert.serial_number
        validity[node] = validity_of(cert)
    revocations = Revocations()
    if keydir.revocation_list.exists():
        revocations = parse_revocation_list(
            keydir.revocation_list.read_bytes(), ca, str(keydir.revocation_list)
        )
    return Keyring(ca, keys, serials, validity, revocations)


def check_in_force(keyring: Keyring, keydir: KeyDir, node: str, now: dt.datetime) -> None:
    """InputError (one line naming the certificate) unless `node`'s own certificate is in
    `keyring` and in force at `now`: not revoked, and valid (`keys add` re-issues it)."""
    path = keydir.cert(node)
    if node not in keyring.keys:
        raise InputError(f"{path}: no certificate for {node}")
    if node in keyring.revoked:
        raise InputError(f"{path}: {node} is revoked (re-issue it first: `keys add`)")
    validity = keyring.validity[node]
    if not validity.covers(now.timestamp()):
        raise InputError(f"{path}: {validity.text()}, not now (re-issue it: `keys add`)")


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
