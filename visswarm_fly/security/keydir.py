"""The swarm's key directory: a CA, one Ed25519 key pair + X.509 certificate per node.

Layout of the MASTER COPY (docs/flight.md, "Keys"), made by `keys init` mode 0700, kept offline by
the operator (`keys init/add/revoke/export` run on it):

    ca.pem            the swarm CA's certificate (every node needs it)
    ca.key            the CA's private key (stays on the master copy, never on a drone)
    ground.pem/.key   the ground station's certificate and private key
    agent-<id>.pem    agent <id>'s certificate (common name `agent-<id>.<serial hex>`)
    agent-<id>.key    agent <id>'s private key
    revoked.crl       the CA-signed revocation list (`keyring.revoke`), once something is revoked

A NODE's directory (`keys export`, `node.export_node`) holds ca.pem, every certificate,
revoked.crl and its own key only; a node refuses anything else (`node.check_node_directory`).

Ed25519 everywhere: rustls (Zenoh's TLS) accepts Ed25519 certificates and client
certificates in TLS 1.3, and the same key signs our message envelopes (`envelope.py`,
domain-separated from TLS's own signatures). Node certificates carry the subject
alternative names of the hosts they are reached at (default 127.0.0.1 and localhost; one
node's own with `keys init --node-host NODE=HOST`) so that Zenoh can verify the listener's
name on connect, and both TLS usages (server and client auth) since every peer listens
and connects.

Every certificate's common name is its node's name and its own serial number
(`transport_name`: `agent-2.5f3c...`), so that no two certificates ever share a transport
identity: Zenoh's access control matches the common name only and its TLS reads no
revocation list, so a revoked certificate of a re-issued node (`keys revoke`, `keys add`)
must match no subject of the configs made after (zenoh_config.py lists the certificates in
force only). Signatures and the access control's rules still speak of the node
(`node_of`). Node certificates are short-lived (`DEFAULT_DAYS`; the CA `CA_DEFAULT_DAYS`):
validity is checked at load and on every signer lookup (keyring.py).

Private keys are written mode 0600; a key that group or others may read, or a symbolic
link, is refused on loading (`load_private_key`). Everything here is pure apart from the
file writes; the time of issue is passed in.
"""

from __future__ import annotations

import datetime as dt
import errno
import ipaddress
import os
import re
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from visswarm_fly.errors import InputError
from visswarm_fly.fadar import envelope_shape

CA = "ca"
GROUND = envelope_shape.GROUND  # "ground"
ROUTER = "router"  # an optional Zenoh router between the nodes (`keys add --router`)
CA_COMMON_NAME = "visswarm-fly swarm CA"
DEFAULT_HOSTS = ("127.0.0.1", "localhost")
DEFAULT_DAYS = 30  # days a node certificate is valid (`keys init/add --days`)
CA_DEFAULT_DAYS = 365  # days the CA is valid when `keys init` is given no --days
MAX_ID = 255  # MAVLink system ids
_AGENT = re.compile(r"^agent-([1-9][0-9]{0,2})$")
_TRANSPORT = re.compile(r"^(ground|router|agent-[1-9][0-9]{0,2})\.([0-9a-f]{1,40})$")


def agent_name(agent_id: int) -> str:
    """The node name (and certificate common name) of agent `agent_id` (1..255)."""
    if not 1 <= int(agent_id) <= MAX_ID:
        raise ValueError(f"agent id {agent_id} is not 1..{MAX_ID}")
    return f"agent-{int(agent_id)}"


def agent_id_of(node: str) -> int | None:
    """The id of node name `agent-<id>`, None for `ground` and `router`; ValueError else."""
    if node in (GROUND, ROUTER):
        return None
    match = _AGENT.match(node)
    if not match or int(match.group(1)) > MAX_ID:
        raise ValueError(f"node {node!r} is not 'ground', 'router' or 'agent-<1..255>'")
    return int(match.group(1))


def transport_name(node: str, serial: int) -> str:
    """The common name of `node`'s certificate with serial number `serial` (its transport
    identity, what the access control matches): `agent-2.5f3c...` (lower-case hex)."""
    agent_id_of(node)
    return f"{node}.{serial:x}"


def node_of(name: str) -> tuple[str, int]:
    """(node, serial) of a certificate common name made by `transport_name`; ValueError
    for any other (e.g. a bare `agent-2`, what certificates carried before)."""
    match = _TRANSPORT.match(name)
    if not match:
        raise ValueError(f"common name {name[:80]!r} is not NODE.SERIAL")
    node = match.group(1)
    agent_id_of(node)  # ValueError for an agent id above 255
    return node, int(match.group(2), 16)


def parse_ids(text: str, where: str = "--ids") -> tuple[int, ...]:
    """Agent ids from "1,3,7" (sorted, unique); InputError naming `where` otherwise."""
    ids: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit() or not 1 <= int(part) <= MAX_ID:
            raise InputError(f"{where}: {part!r} is not an agent id 1..{MAX_ID}")
        ids.add(int(part))
    return tuple(sorted(ids))


@dataclass(frozen=True)
class KeyDir:
    """Where each file of a key directory is (nothing is read by constructing one)."""

    path: Path

    @property
    def ca_cert(self) -> Path:
        return self.path / f"{CA}.pem"

    @property
    def ca_key(self) -> Path:
        return self.path / f"{CA}.key"

    @property
    def revocation_list(self) -> Path:
        return self.path / "revoked.crl"

    def cert(self, node: str) -> Path:
        return self.path / f"{node}.pem"

    def key(self, node: str) -> Path:
        return self.path / f"{node}.key"

    def nodes(self) -> tuple[str, ...]:
        """Names of the nodes with a certificate here: `ground`, `router`, agents by id."""
        found = []
        for path in self.path.glob("*.pem"):
            try:
                agent_id_of(path.stem)
            except ValueError:
                continue
            found.append(path.stem)
        order = {GROUND: 0, ROUTER: 1}
        return tuple(sorted(found, key=lambda n: (order.get(n, 2), agent_id_of(n) or 0)))


# ---------------------------------------------------------------------------- issue


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _san(hosts: Iterable[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def check_hosts(hosts: Sequence[str], where: str = "--host") -> tuple[str, ...]:
    """`hosts` if each is an IP address or a DNS name; InputError naming `where` otherwise."""
    label = r"[A-Za-z0-9]([A-Za-z0-9\-]{0,61}[A-Za-z0-9])?"
    dns = re.compile(rf"^(?=.{{1,253}}$){label}(\.{label})*$")
    for host in hosts:
        try:
            ipaddress.ip_address(host)
        except ValueError:
            if not dns.match(host):
                raise InputError(f"{where}: {host!r} is not an IP address or DNS name") from None
    return tuple(hosts)


def _key_usage(sign: bool, ca: bool) -> x509.KeyUsage:
    """Digital signatures (a node: TLS and envelopes) or certificate + CRL signing (the CA)."""
    return x509.KeyUsage(
        digital_signature=sign,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=False,
        key_cert_sign=ca,
        crl_sign=ca,
        encipher_only=False,
        decipher_only=False,
    )


def make_ca(now: dt.datetime, days: int) -> tuple[Ed25519PrivateKey, x509.Certificate]:
    """A fresh swarm CA: self-signed, may sign node certificates and revocation lists."""
    key = Ed25519PrivateKey.generate()
    name = _name(CA_COMMON_NAME)
    public = key.public_key()
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_key_usage(sign=False, ca=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .sign(key, None)
    )
    return key, cert


def make_node_cert(
    node: str,
    ca_key: Ed25519PrivateKey,
    ca_cert: x509.Certificate,
    hosts: Sequence[str],
    now: dt.datetime,
    days: int,
) -> tuple[Ed25519PrivateKey, x509.Certificate]:
    """A key pair for `node` and its certificate signed by the CA, valid `days` days from
    `now` (never past the CA's end), common name `transport_name(node, its serial)`."""
    agent_id_of(node)
    key = Ed25519PrivateKey.generate()
    public = key.public_key()
    ca_ski = ca_cert.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value
    serial = x509.random_serial_number()
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(transport_name(node, serial)))
        .issuer_name(ca_cert.subject)
        .public_key(public)
        .serial_number(serial)
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(min(now + dt.timedelta(days=days), ca_cert.not_valid_after_utc))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_key_usage(sign=True, ca=False), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .add_extension(_san(hosts), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ca_ski), critical=False
        )
        .sign(ca_key, None)
    )
    return key, cert


# ---------------------------------------------------------------------------- files


def write_private_key(path: Path, key: Ed25519PrivateKey) -> None:
    """Write `key` as unencrypted PKCS#8 PEM, created mode 0600 (never overwrites)."""
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise InputError(f"{path}: exists already (keys are never overwritten)") from None
    with os.fdopen(fd, "wb") as handle:
        os.fchmod(handle.fileno(), 0o600)  # whatever the umask said
        handle.write(pem)


def write_certificate(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    path.chmod(0o644)


def load_private_key(path: Path) -> Ed25519PrivateKey:
    """The Ed25519 private key at `path`; InputError if missing, a symbolic link (opened
    with O_NOFOLLOW: a link is never followed to a key elsewhere), readable by others, or
    bad."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise InputError(
                f"{path}: private key: a symbolic link (keys are opened without following"
                " links: put the key file itself here)"
            ) from None
        raise InputError(f"{path}: private key: {error.strerror}") from None
    with os.fdopen(fd, "rb") as handle:
        mode = os.fstat(handle.fileno()).st_mode
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise InputError(
                f"{path}: private key: mode {stat.S_IMODE(mode):04o} lets others read it"
                f" (chmod 600 {path})"
            )
        data = handle.read()
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError) as error:
        raise InputError(f"{path}: private key: {str(error)[:80]}") from None
    if not isinstance(key, Ed25519PrivateKey):
        raise InputError(f"{path}: private key: not an Ed25519 key")
    return key


def load_certificate(path: Path) -> x509.Certificate:
    """The PEM certificate at `path`; InputError if missing or not one."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise InputError(f"{path}: certificate: {error.strerror}") from None
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError as error:
        raise InputError(f"{path}: certificate: {str(error)[:80]}") from None


def common_name(cert: x509.Certificate) -> str:
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


def issue_nodes(
    keydir: KeyDir,
    nodes: Sequence[str],
    hosts: Sequence[str],
    now: dt.datetime,
    days: int,
    replace: frozenset[str] = frozenset(),
    node_hosts: Mapping[str, Sequence[str]] | None = None,
) -> None:
    """Write a key and certificate for each of `nodes`, signed by the directory's CA,
    valid `days` days from `now`.

    A node's certificate names the hosts `node_hosts[node]` if given (its own host names
    only), else `hosts` (every such node the same). A node that has a certificate already
    is refused unless it is in `replace` (its current certificate is no longer in force:
    revoked, or expired; that is how a key is rotated). The new certificate's serial, and
    so its common name, is new: the one replaced matches nothing the new configs list.
    """
    node_hosts = node_hosts or {}
    ca_key = load_private_key(keydir.ca_key)
    ca_cert = load_certificate(keydir.ca_cert)
    for node in nodes:
        if keydir.cert(node).exists() and node not in replace:
            raise InputError(
                f"{keydir.cert(node)}: {node} exists already and is in force (revoke it"
                " first to re-issue)"
            )
    for node in nodes:
        own_hosts = node_hosts.get(node, hosts)
        key, cert = make_node_cert(node, ca_key, ca_cert, own_hosts, now, days)
        if node in replace:
            keydir.key(node).unlink(missing_ok=True)
        write_private_key(keydir.key(node), key)
        write_certificate(keydir.cert(node), cert)


def init_keydir(
    path: Path,
    agent_ids: Sequence[int],
    hosts: Sequence[str],
    now: dt.datetime,
    days: int,
    router: bool = False,
    node_hosts: Mapping[str, Sequence[str]] | None = None,
    ca_days: int | None = None,
) -> KeyDir:
    """A new key directory at `path` (the offline master copy, made mode 0700: it holds
    the CA's key): CA (valid `ca_days`, default `days`), ground station, agents
    `agent_ids` (and router) valid `days`; `node_hosts` as in `issue_nodes`."""
    keydir = KeyDir(path)
    if keydir.ca_cert.exists() or keydir.ca_key.exists():
        raise InputError(f"{keydir.ca_cert}: a swarm CA exists already (use `keys add`)")
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    path.chmod(0o700)  # whatever the umask said, or the mode of an existing directory
    ca_key, ca_cert = make_ca(now, days if ca_days is None else ca_days)
    write_private_key(keydir.ca_key, ca_key)
    write_certificate(keydir.ca_cert, ca_cert)
    nodes = [GROUND, *([ROUTER] if router else []), *(agent_name(k) for k in agent_ids)]
    issue_nodes(keydir, nodes, hosts, now, days, node_hosts=node_hosts)
    return keydir
