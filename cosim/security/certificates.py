"""A run's certificate authority and one certificate per participant, and the checks a process
makes on its own keys before it opens a session with them.

A key folder holds `ca.crt` (the run's CA, which every session trusts and nothing else),
`ca.key` (kept with whoever issues certificates; no session needs it), and `<name>.crt` with
`<name>.key` for each participant: `orchestrator` and every vessel id, the name being the
certificate's common name, which the access control binds its rights to. Keys are ECDSA P-256,
written owner-only (0600) and never printed.

The orchestrator's certificate is the run's only server certificate (extended key usage server
and client auth), with its host names and addresses as SubjectAltName: the agents' TLS (rustls,
inside Zenoh) checks that the certificate names the address they dial. Vessel certificates are
client-only (no SubjectAltName, extended key usage client auth), so a stolen vessel key cannot
pose as the orchestrator.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
import stat
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from cosim.errors import CosimError

ORCHESTRATOR = "orchestrator"  # the orchestrator's common name
CA_CERTIFICATE = "ca.crt"
CA_KEY = "ca.key"
DEFAULT_DAYS = 30  # a trial's keys: long enough for its runs, short enough to lose their worth soon
THROWAWAY_DAYS = 7  # keys of one spawned local run (gone with its temporary folder)
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")
_CLOCK_SKEW = dt.timedelta(minutes=5)  # certificates start a little in the past: machines' clocks differ
_NAME = re.compile(r"[A-Za-z0-9_-]+")  # a participant's name: a vessel id or `orchestrator`
_HOST = re.compile(r"(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*")

_Extension = TypeVar("_Extension", bound=x509.ExtensionType)


class CertificateError(CosimError):
    """A key folder, certificate or key that cannot be used for a run."""


@dataclass(frozen=True)
class TlsIdentity:
    """What one session presents and trusts: the run's CA, its own certificate and key (files)."""

    name: str  # the certificate's common name
    ca: Path
    certificate: Path
    private_key: Path


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def check_name(name: str) -> str:
    if not _NAME.fullmatch(name):
        raise CertificateError(f"participant name {name!r}: expected letters, digits, '_' or '-'")
    if name == "ca":
        raise CertificateError("participant name 'ca' is the run CA's own (ca.crt)")
    return name


def _host_name(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host.strip("[]")))
    except ValueError:
        pass
    if not _HOST.fullmatch(host):
        raise CertificateError(f"host {host!r}: expected an IP address or a DNS name")
    return x509.DNSName(host.lower())


def _write_private_key(path: Path, key: ec.EllipticCurvePrivateKey, *, replace: bool) -> None:
    """PKCS#8 PEM, unencrypted (Zenoh reads it unattended), created owner-only: never readable
    by anyone else, not even for a moment."""
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    target = path.with_name(path.name + ".new") if replace else path
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL
    try:
        descriptor = os.open(target, flags, 0o600)
    except FileExistsError:
        raise CertificateError(f"{target}: already there; it is never overwritten") from None
    with os.fdopen(descriptor, "wb") as file:
        file.write(data)
    if replace:
        os.replace(target, path)


def _write_certificate(path: Path, certificate: x509.Certificate, *, replace: bool) -> None:
    if path.exists() and not replace:
        raise CertificateError(f"{path}: already there; it is never overwritten")
    path.write_bytes(certificate.public_bytes(serialization.Encoding.PEM))
    path.chmod(0o644)


def _ca_certificate(key: ec.EllipticCurvePrivateKey, label: str, start: dt.datetime, end: dt.datetime) -> x509.Certificate:
    name = x509.Name([
        x509.NameAttribute(NameOID.COMMON_NAME, "cosim run CA"),
        x509.NameAttribute(NameOID.ORGANIZATION_NAME, label),
    ])
    public = key.public_key()
    return (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True, content_commitment=False, key_encipherment=False, data_encipherment=False,
                key_agreement=False, key_cert_sign=True, crl_sign=True, encipher_only=False, decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .sign(key, hashes.SHA256())
    )


def issue_certificate(
    ca_certificate: x509.Certificate,
    ca_key: ec.EllipticCurvePrivateKey,
    name: str,
    key: ec.EllipticCurvePrivateKey,
    *,
    start: dt.datetime,
    end: dt.datetime,
    hosts: Sequence[str] = (),
) -> x509.Certificate:
    """A participant's certificate: common name `name`; the orchestrator's (server and client
    auth) names `hosts` as SubjectAltName, a vessel's is client auth only."""
    check_name(name)
    server = name == ORCHESTRATOR
    public = key.public_key()
    organization = ca_certificate.subject.get_attributes_for_oid(NameOID.ORGANIZATION_NAME)
    subject = [x509.NameAttribute(NameOID.COMMON_NAME, name), *organization]
    usages = [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH] if server else [ExtendedKeyUsageOID.CLIENT_AUTH]
    builder = (
        x509.CertificateBuilder()
        .subject_name(x509.Name(subject))
        .issuer_name(ca_certificate.subject)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True, content_commitment=False, key_encipherment=False, data_encipherment=False,
                key_agreement=False, key_cert_sign=False, crl_sign=False, encipher_only=False, decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
    )
    if server:
        names = list(dict.fromkeys([*LOOPBACK_HOSTS, *hosts]))
        builder = builder.add_extension(x509.SubjectAlternativeName([_host_name(h) for h in names]), critical=False)
    return builder.sign(ca_key, hashes.SHA256())


def _validity(days: float, now: dt.datetime | None) -> tuple[dt.datetime, dt.datetime]:
    if not days > 0:
        raise CertificateError(f"validity of {days} days: expected a positive number")
    start = (now or _now()) - _CLOCK_SKEW
    return start, start + _CLOCK_SKEW + dt.timedelta(days=days)


class KeyFolder:
    """The key folder of a run, as `cosim keys init` makes it."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)

    def certificate_path(self, name: str) -> Path:
        return self.folder / f"{check_name(name)}.crt"

    def key_path(self, name: str) -> Path:
        return self.folder / f"{check_name(name)}.key"

    @property
    def ca_path(self) -> Path:
        return self.folder / CA_CERTIFICATE

    # -- making keys --------------------------------------------------------------------------

    def init(
        self, label: str, names: Iterable[str], *, hosts: Sequence[str] = (), days: float = DEFAULT_DAYS,
        keep_ca_key: bool = True, now: dt.datetime | None = None,
    ) -> list[Path]:
        """A new CA and one certificate per name (and the orchestrator); returns the files written.
        Without `keep_ca_key` the CA's key never touches the disk (throw-away keys)."""
        names = [check_name(n) for n in names]
        if ORCHESTRATOR in names:
            raise CertificateError(f"a vessel is called {ORCHESTRATOR!r}, the orchestrator's certificate name")
        names = [ORCHESTRATOR, *names]
        for host in hosts:
            _host_name(host)
        if (self.folder / CA_KEY).exists() or self.ca_path.exists():
            raise CertificateError(f"{self.folder}: already holds a run CA; `cosim keys add` issues more certificates")
        if self.folder.exists() and any(self.folder.iterdir()):
            raise CertificateError(f"{self.folder}: is not empty; a run's keys go into a folder of their own")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.folder.chmod(0o700)
        start, end = _validity(days, now)
        ca_key = ec.generate_private_key(ec.SECP256R1())
        # The CA outlives its certificates a little, so that certificates issued later still chain.
        ca = _ca_certificate(ca_key, label, start, end + dt.timedelta(days=days))
        written = []
        if keep_ca_key:
            _write_private_key(self.folder / CA_KEY, ca_key, replace=False)
            written.append(self.folder / CA_KEY)
        _write_certificate(self.ca_path, ca, replace=False)
        written.append(self.ca_path)
        for name in names:
            written += self._issue(ca, ca_key, name, hosts if name == ORCHESTRATOR else (), start, end, replace=False)
        return written

    def add(
        self, name: str, *, hosts: Sequence[str] = (), days: float = DEFAULT_DAYS, replace: bool = False,
        now: dt.datetime | None = None,
    ) -> list[Path]:
        """One more certificate from the folder's CA (a new vessel, or a renewal with `replace`)."""
        check_name(name)
        ca, ca_key = self._load_ca_pair()
        if not replace and (self.key_path(name).exists() or self.certificate_path(name).exists()):
            raise CertificateError(f"{self.certificate_path(name)}: already there; --replace issues a new one")
        start, end = _validity(days, now)
        return self._issue(ca, ca_key, name, hosts, start, end, replace=replace)

    def _issue(self, ca: x509.Certificate, ca_key: ec.EllipticCurvePrivateKey, name: str, hosts: Sequence[str],
               start: dt.datetime, end: dt.datetime, *, replace: bool) -> list[Path]:
        key = ec.generate_private_key(ec.SECP256R1())
        certificate = issue_certificate(ca, ca_key, name, key, start=start, end=end, hosts=hosts)
        _write_private_key(self.key_path(name), key, replace=replace)
        _write_certificate(self.certificate_path(name), certificate, replace=replace)
        return [self.key_path(name), self.certificate_path(name)]

    def _load_ca_pair(self) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
        ca = self._read_certificate(self.ca_path)
        key = self._read_private_key(self.folder / CA_KEY)
        if not _same_key(key, ca):
            raise CertificateError(f"{self.folder / CA_KEY}: is not the key of {self.ca_path}")
        return ca, key

    # -- using keys ---------------------------------------------------------------------------

    def identity(self, name: str, *, now: dt.datetime | None = None) -> TlsIdentity:
        """The files a session of `name` needs, after every check that can be made here: the CA is
        a CA and valid, the certificate is `name`'s, issued by that CA, valid now, and the key is
        its key and readable by its owner only. Each failure is one line naming the file."""
        now = now or _now()
        ca = self._read_certificate(self.ca_path)
        constraints = _extension(ca, x509.BasicConstraints)
        if constraints is None or not constraints.ca:
            raise CertificateError(f"{self.ca_path}: is not a CA certificate")
        _check_time(self.ca_path, "the run's CA", ca, now, "`cosim keys init` makes a new key folder")
        path = self.certificate_path(name)
        certificate = self._read_certificate(path, missing_hint=f"; `cosim keys add {self.folder} {name}` issues it")
        common_name = common_name_of(certificate)
        if common_name != name:
            raise CertificateError(f"{path}: is the certificate of {common_name!r}, not of {name!r}")
        try:
            certificate.verify_directly_issued_by(ca)
        except (ValueError, TypeError, InvalidSignature):
            raise CertificateError(f"{path}: was not issued by this run's CA ({self.ca_path})") from None
        _check_time(path, name, certificate, now, f"`cosim keys add {self.folder} {name} --replace` issues a new one")
        key_path = self.key_path(name)
        key = self._read_private_key(key_path)
        if not _same_key(key, certificate):
            raise CertificateError(f"{key_path}: is not the key of {path}")
        return TlsIdentity(name, self.ca_path, path, key_path)

    def server_hosts(self) -> list[str] | None:
        """The names and addresses the orchestrator's certificate is valid for (None without it)."""
        path = self.certificate_path(ORCHESTRATOR)
        if not path.exists():
            return None
        return certificate_hosts(self._read_certificate(path))

    def _read_certificate(self, path: Path, missing_hint: str = "") -> x509.Certificate:
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise CertificateError(f"{path}: no such certificate{missing_hint}") from None
        except OSError as error:
            raise CertificateError(f"{path}: cannot read it ({error.strerror})") from None
        try:
            return x509.load_pem_x509_certificate(data)
        except ValueError:
            raise CertificateError(f"{path}: not a PEM certificate") from None

    def _read_private_key(self, path: Path) -> ec.EllipticCurvePrivateKey:
        try:
            mode = stat.S_IMODE(path.stat().st_mode)
        except FileNotFoundError:
            raise CertificateError(f"{path}: no such key") from None
        if mode & 0o077:
            raise CertificateError(f"{path}: can be read by others (mode {mode:04o}); `chmod 600 {path}`")
        try:
            key = serialization.load_pem_private_key(path.read_bytes(), password=None)
        except (ValueError, TypeError):
            raise CertificateError(f"{path}: not an unencrypted PEM private key") from None
        except OSError as error:
            raise CertificateError(f"{path}: cannot read it ({error.strerror})") from None
        if not isinstance(key, ec.EllipticCurvePrivateKey):
            raise CertificateError(f"{path}: not an ECDSA key")
        return key


def _extension(certificate: x509.Certificate, kind: type[_Extension]) -> _Extension | None:
    try:
        return certificate.extensions.get_extension_for_class(kind).value
    except x509.ExtensionNotFound:
        return None


def _same_key(key: ec.EllipticCurvePrivateKey, certificate: x509.Certificate) -> bool:
    spki = serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo
    return key.public_key().public_bytes(*spki) == certificate.public_key().public_bytes(*spki)


def _check_time(path: Path, whose: str, certificate: x509.Certificate, now: dt.datetime, hint: str) -> None:
    if now > certificate.not_valid_after_utc:
        raise CertificateError(
            f"{path}: the certificate of {whose} expired on {certificate.not_valid_after_utc:%Y-%m-%d %H:%M} UTC; {hint}"
        )
    if now < certificate.not_valid_before_utc:
        raise CertificateError(
            f"{path}: the certificate of {whose} is not valid before "
            f"{certificate.not_valid_before_utc:%Y-%m-%d %H:%M} UTC (is this machine's clock right?)"
        )


def common_name_of(certificate: x509.Certificate) -> str:
    names = certificate.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


def certificate_hosts(certificate: x509.Certificate) -> list[str]:
    names = _extension(certificate, x509.SubjectAlternativeName)
    if names is None:
        return []
    return [str(value) for value in names.get_values_for_type(x509.DNSName)] + [
        str(value) for value in names.get_values_for_type(x509.IPAddress)
    ]


def names_host(hosts: Sequence[str], host: str) -> bool:
    """Whether a certificate naming `hosts` is valid for `host` (an address or a DNS name;
    DNS wildcards are not issued here, so names compare exactly)."""
    host = host.strip("[]")
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return host.lower() in (h.lower() for h in hosts)
    for name in hosts:
        try:
            if ipaddress.ip_address(name) == address:
                return True
        except ValueError:
            continue
    return False
