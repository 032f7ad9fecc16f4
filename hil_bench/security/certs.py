"""Certificates for Zenoh with mutual TLS: a rig CA and one certificate per node.

``hil-bench certs --out DIR`` writes ``ca.pem`` (the rig's own certificate authority, the
only one the sessions trust) and, for the router and each node (plant, ECU, monitor),
``<name>.pem`` and ``<name>-key.pem``. A node's certificate names the node in its subject
common name (``hil-bench-plant``, ...): the router's access-control rules find the node by
it (Zenoh's ``cert_common_names`` subjects, :mod:`hil_bench.security.zenoh_acl`). Every
certificate carries the host names and addresses given (``--host``; default ``localhost`` and
``127.0.0.1``) as subject alternative names, which is what a TLS client checks against the
endpoint it dials (rustls, under Zenoh, reads only the SAN), and both TLS client and server
usages, since a node may listen (peer mode) as well as connect.

Keys: ECDSA P-256 (accepted by rustls, small and fast to verify), private keys written
owner-only (0600) as unencrypted PKCS#8 — Zenoh reads them unattended at start-up, so protect
the folder (a Docker secret, a 0700 directory). Certificates are valid for
``--days`` (default 365). The CA key stays in the folder to issue more; move it offline on a
real rig. Uses the ``cryptography`` package; nothing hand-made.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from hil_bench.errors import InputError

#: The sessions that get a certificate: the router and the three nodes.
SESSIONS = ("router", "plant", "ecu", "monitor")
CN_PREFIX = "hil-bench-"
DEFAULT_HOSTS = ("localhost", "127.0.0.1")
DEFAULT_DAYS = 365


def common_name(session: str) -> str:
    """The certificate subject CN of a session (what the access-control rules match)."""
    return f"{CN_PREFIX}{session}"


@dataclass(frozen=True)
class CertFiles:
    """Paths of one session's certificate and private key."""

    cert: Path
    key: Path


def cert_files(out: Path, session: str) -> CertFiles:
    return CertFiles(out / f"{session}.pem", out / f"{session}-key.pem")


def _san(hosts: Sequence[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        os.fchmod(f.fileno(), 0o600)
        f.write(pem)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def make_certificates(
    out: Path,
    hosts: Sequence[str] = DEFAULT_HOSTS,
    days: int = DEFAULT_DAYS,
    now: dt.datetime | None = None,
) -> dict[str, CertFiles]:
    """Write the CA and every session's certificate into ``out``; refuses a folder that
    already holds any of them (InputError), so a CA is never replaced by accident."""
    if not hosts:
        raise InputError("--host", "", "at least one host name or address", "none")
    if days < 1:
        raise InputError("--days", "", "a validity of at least one day", str(days))
    names = ["ca", *SESSIONS]
    existing = [p.name for n in names for p in cert_files(out, n).__dict__.values() if p.exists()]
    if existing:
        raise InputError(str(out), "", "a folder without certificates", ", ".join(sorted(existing)))
    out.mkdir(parents=True, exist_ok=True)
    now = now or dt.datetime.now(dt.timezone.utc)
    start, end = now - dt.timedelta(minutes=5), now + dt.timedelta(days=days)

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"{CN_PREFIX}ca")])
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=False,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False)
        .sign(ca_key, hashes.SHA256())
    )
    files = {"ca": cert_files(out, "ca")}
    _write_key(files["ca"].key, ca_key)
    _write_cert(files["ca"].cert, ca)

    for session in SESSIONS:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (
            x509.CertificateBuilder()
            .subject_name(
                x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name(session))])
            )
            .issuer_name(ca_name)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(
                x509.KeyUsage(
                    digital_signature=True,
                    content_commitment=False,
                    key_encipherment=False,
                    data_encipherment=False,
                    key_agreement=False,
                    key_cert_sign=False,
                    crl_sign=False,
                    encipher_only=False,
                    decipher_only=False,
                ),
                critical=True,
            )
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
            .add_extension(_san(hosts), critical=False)
            .add_extension(
                x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), False
            )
            .sign(ca_key, hashes.SHA256())
        )
        files[session] = cert_files(out, session)
        _write_key(files[session].key, key)
        _write_cert(files[session].cert, cert)
    return files
