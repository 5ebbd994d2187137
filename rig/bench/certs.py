"""Certificates for trying TLS on loopback: a CA and the certificates it signs, made with
``cryptography`` (a dev dependency) on EC P-256 keys, which are quick to make. For the
tests and ``rig bench --telemetry-security`` only: a lab makes its own with its own CA
(docs/deployment.md).

``make_ca(dir, name)`` writes ``<name>-ca.pem`` (and keeps its key in memory);
``ca.issue(dir, name, ...)`` writes ``<name>.pem`` and ``<name>-key.pem``, a certificate
for ``127.0.0.1`` and ``localhost`` (its subjectAltName, which a client's
``verify_name_on_connect`` checks), valid from ``not_before`` for ``days``.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Issued:
    cert: Path
    key: Path


@dataclass
class Authority:
    """A CA: its certificate's file, and its key and name to sign with."""

    cert: Path
    _key: Any
    _name: Any

    def issue(
        self,
        folder: str | Path,
        name: str,
        days: float = 1.0,
        not_before: dt.datetime | None = None,
        client: bool = False,
    ) -> Issued:
        """A certificate for ``127.0.0.1``/``localhost`` signed by this CA, with common
        name ``name``; ``not_before`` in the past and a short ``days`` make an expired one."""
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes
        from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

        key = _ec_key()
        start = not_before or dt.datetime.now(dt.UTC) - dt.timedelta(minutes=5)
        usage = ExtendedKeyUsageOID.CLIENT_AUTH if client else ExtendedKeyUsageOID.SERVER_AUTH
        cert = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(self._name)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(start + dt.timedelta(days=days))
            .add_extension(
                x509.SubjectAlternativeName(
                    [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
                ),
                critical=False,
            )
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
            .sign(self._key, hashes.SHA256())
        )
        folder = Path(folder)
        out = Issued(folder / f"{name}.pem", folder / f"{name}-key.pem")
        _write(out.cert, cert)
        _write_key(out.key, key)
        return out


def _ec_key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _write(path: Path, cert) -> None:
    from cryptography.hazmat.primitives import serialization

    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def _write_key(path: Path, key) -> None:
    from cryptography.hazmat.primitives import serialization

    path.write_bytes(
        key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    )
    path.chmod(0o600)


def make_ca(folder: str | Path, name: str = "rig-test", days: float = 1.0) -> Authority:
    """A self-signed CA, valid from five minutes ago for ``days``, written to
    ``<folder>/<name>-ca.pem``."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import NameOID

    key = _ec_key()
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"{name} CA")])
    start = dt.datetime.now(dt.UTC) - dt.timedelta(minutes=5)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(start + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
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
        .sign(key, hashes.SHA256())
    )
    path = Path(folder) / f"{name}-ca.pem"
    _write(path, cert)
    return Authority(path, key, subject)
