"""Explicit Zenoh configuration for one process of a run, a session that closes with its block,
and the few declarations both ends of the lockstep protocol make.

Nothing is left to Zenoh's defaults that could make a run reach beyond what it was told:
listening and connecting endpoints are exactly the ones given, multicast scouting is off
unless asked for, and peers find each other only by gossip through the sessions they were
told to connect to.

With TLS (a `TlsIdentity` from the run's key folder) a run is a star: the orchestrator is a
router, the agents are its clients, every link is `tls/` with mutual authentication against the
run's CA only, and the router applies the run's access control, knowing each session by its
certificate's common name. Without TLS, listening on anything but loopback is refused unless
`insecure` says the user means it.
"""

from __future__ import annotations

import ipaddress
import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Literal

import zenoh

from cosim.errors import RunFault
from cosim.security.certificates import TlsIdentity
from cosim.transport.keys import RunKeys
from cosim.transport.protocol import Event, EventKind, Mailbox

ZenohMode = Literal["peer", "client", "router"]
MODES: tuple[ZenohMode, ...] = ("peer", "client", "router")

# How often a session retries an endpoint that is not up yet (the orchestrator may start last).
_RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}


SECURE_PROTOCOLS = ("tls",)
_LOCAL_PROTOCOLS = ("unixsock-stream", "unixpipe", "vsock")  # never reachable from another machine


def endpoint_host(endpoint: str) -> tuple[str, str]:
    """(protocol, host) of an endpoint like `tcp/10.0.0.1:7447`, `tls/[::1]:7447#iface=lo`."""
    protocol, _, address = endpoint.partition("/")
    address = re.split(r"[#?]", address, maxsplit=1)[0]
    if address.startswith("["):
        host = address[1:].split("]", 1)[0]
    else:
        host = address.rsplit(":", 1)[0] if ":" in address else address
    return protocol, host


def is_loopback(endpoint: str) -> bool:
    """Whether only this machine can reach `endpoint`."""
    protocol, host = endpoint_host(endpoint)
    if protocol in _LOCAL_PROTOCOLS:
        return True
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass
class ZenohSettings:
    """Where one process listens, whom it connects to, the key prefix of its runs, and its
    security: the TLS identity it presents, the access control it applies (a router's), or the
    user's word that a plain session may listen beyond loopback."""

    mode: ZenohMode = "peer"
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    multicast_scouting: bool = False
    prefix: str = "cosim"
    connect_timeout: float = 30.0  # seconds a client keeps retrying its router before giving up
    tls: TlsIdentity | None = None
    access_control: dict[str, Any] | None = None
    insecure: bool = False

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"zenoh mode {self.mode!r} is not one of {', '.join(MODES)}")
        if self.mode == "client" and not self.connect and not self.multicast_scouting:
            raise ValueError("a zenoh client needs a router endpoint in `connect` (multicast scouting is off)")
        if self.tls is not None:
            self._check_secure()
        elif not self.insecure:
            exposed = [endpoint for endpoint in self.listen if not is_loopback(endpoint)]
            if exposed:
                raise ValueError(
                    f"refusing to listen on {', '.join(exposed)} without TLS: anyone who reaches it could join the "
                    "run, read it and steer any vessel; give the run's keys (--keys DIR, see `cosim keys init`) "
                    "or pass --insecure"
                )
        if self.access_control is not None and (self.tls is None or self.mode != "router"):
            raise ValueError("access control is applied by the run's router, and binds to TLS certificates")

    def _check_secure(self) -> None:
        if self.mode == "peer":
            raise ValueError(
                "a run with TLS is a star: the orchestrator is a router, the agents are its clients "
                "(so every message passes its access control); peer mode is for plain runs"
            )
        if self.mode == "client" and self.listen:
            raise ValueError(f"a client of a run with TLS listens on nothing, not on {', '.join(self.listen)}")
        if self.multicast_scouting:
            raise ValueError("a run with TLS connects only where it is told: multicast scouting must stay off")
        plain = [e for e in (*self.listen, *self.connect) if endpoint_host(e)[0] not in SECURE_PROTOCOLS]
        if plain:
            raise ValueError(
                f"with TLS every endpoint is tls/: {', '.join(plain)} "
                f"(e.g. {plain[0].replace(endpoint_host(plain[0])[0] + '/', 'tls/', 1)})"
            )

    @property
    def secure(self) -> bool:
        return self.tls is not None

    def run_keys(self, run_id: str) -> RunKeys:
        return RunKeys(self.prefix, run_id)


def check_prefix(keys: RunKeys, settings: ZenohSettings) -> None:
    """Keys under another prefix than the settings say would make a run that never starts."""
    if keys.prefix != settings.prefix:
        raise ValueError(f"run keys use prefix {keys.prefix!r} but the zenoh settings say {settings.prefix!r}")


def build_config(settings: ZenohSettings) -> zenoh.Config:
    """A Zenoh configuration stating every choice that decides who talks to whom."""
    config = zenoh.Config()

    def put(key: str, value: object) -> None:
        config.insert_json5(key, json.dumps(value))

    put("mode", settings.mode)
    put("listen/endpoints", list(settings.listen))
    put("listen/exit_on_failure", True)  # a taken port is an error, not a silent second network
    put("connect/endpoints", list(settings.connect))
    put("connect/retry", _RETRY)
    if settings.mode == "client":
        # Wait for the router instead of failing at once: processes of a run start in any order.
        put("connect/timeout_ms", int(settings.connect_timeout * 1000))
        put("connect/exit_on_failure", False)
    put("scouting/multicast/enabled", settings.multicast_scouting)
    # Peers of a mesh connect to the orchestrator only; gossip over those links tells each
    # peer where the others listen, so they connect directly (peer-to-peer routing needs it).
    # A TLS run is a star: nobody learns of anyone but the router.
    gossip = settings.mode in ("peer", "router") and settings.tls is None
    put("scouting/gossip/enabled", gossip)
    if gossip:
        put("scouting/gossip/multihop", False)
        put("scouting/gossip/autoconnect", {"router": [], "peer": ["router", "peer"]})
    if settings.tls is not None:
        put("transport/link/protocols", list(SECURE_PROTOCOLS))
        put("transport/link/tls", tls_config(settings.tls, listening=bool(settings.listen)))
    if settings.access_control is not None:
        put("access_control", settings.access_control)
    return config


def tls_config(identity: TlsIdentity, *, listening: bool) -> dict[str, Any]:
    """Mutual TLS against the run's CA alone: a session shows its certificate both ways, checks
    the other's against that CA, and (connecting) checks that the server's certificate names the
    address dialled. A link closes when the certificate it was opened with expires."""
    config: dict[str, Any] = {
        "root_ca_certificate": str(identity.ca),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
        "connect_certificate": str(identity.certificate),
        "connect_private_key": str(identity.private_key),
    }
    if listening:
        config["listen_certificate"] = str(identity.certificate)
        config["listen_private_key"] = str(identity.private_key)
    return config


# What a TLS session that cannot connect is told: Zenoh only says it timed out.
TLS_REFUSAL_HINT = (
    "nobody listens there, or the TLS handshake failed: a certificate of another CA, expired, or an "
    "orchestrator certificate that does not name the address dialled"
)

_logging_started = False
_RUST_SOURCE_LOCATION = re.compile(r"\s+at /\S+\.rs:\d+\.?")  # zenoh's errors end in its source paths


def quiet_zenoh_logs() -> None:
    """Zenoh logs to stdout; keep it to errors unless RUST_LOG says otherwise."""
    global _logging_started
    if not _logging_started:
        zenoh.init_log_from_env_or("error")
        _logging_started = True


@contextmanager
def open_session(settings: ZenohSettings) -> Iterator[zenoh.Session]:
    """A session for the duration of a `with` block: nothing of it outlives the run."""
    quiet_zenoh_logs()
    try:
        session = zenoh.open(build_config(settings))
    except zenoh.ZError as error:
        cause = _RUST_SOURCE_LOCATION.sub("", str(error))
        if settings.tls is not None and "Unable to connect" in cause:
            cause += f" ({TLS_REFUSAL_HINT})"
        raise RunFault(
            f"cannot open a zenoh {settings.mode} session (listen {settings.listen}, "
            f"connect {settings.connect}): {cause}"
        ) from None
    with session:
        yield session


def session_id(session: zenoh.Session) -> str:
    """The session's Zenoh id as the hex text Zenoh prints, the name its tokens carry."""
    return str(session.zid())


class LockstepPublisher:
    """Puts frames on one key, each carrying the sending session's id as its attachment: the
    receivers check it against the session that holds the sender's liveliness token."""

    __slots__ = ("_origin", "_publisher", "key")

    def __init__(self, publisher: zenoh.Publisher, origin: str) -> None:
        self._publisher = publisher
        self._origin = zenoh.ZBytes(origin.encode())
        self.key = str(publisher.key_expr)

    def put(self, frame: bytes) -> None:
        self._publisher.put(frame, attachment=self._origin)


def declare_lockstep_publisher(session: zenoh.Session, key: str) -> LockstepPublisher:
    """Lockstep messages are never dropped under load (it would stall the barrier) and are
    sent at once rather than batched (each tick waits on them)."""
    publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    return LockstepPublisher(publisher, session_id(session))


def subscribe_frames(
    session: zenoh.Session, key: str, mailbox: Mailbox, kind: EventKind, source: str
) -> zenoh.Subscriber:
    """Post every sample on `key` to the mailbox as (kind, source, payload bytes, the session id
    it says it came from: b"" when it says none)."""

    def on_sample(sample: zenoh.Sample) -> None:
        attachment = sample.attachment
        origin = b"" if attachment is None else attachment.to_bytes()
        mailbox.post(Event(kind, source, sample.payload.to_bytes(), origin))

    return session.declare_subscriber(key, on_sample)


def subscribe_liveliness(session: zenoh.Session, key: str, mailbox: Mailbox) -> zenoh.Subscriber:
    """Post ALIVE/GONE events for tokens matching `key`, including those already alive."""

    def on_sample(sample: zenoh.Sample) -> None:
        kind = EventKind.ALIVE if sample.kind == zenoh.SampleKind.PUT else EventKind.GONE
        mailbox.post(Event(kind, str(sample.key_expr), b""))

    return session.liveliness().declare_subscriber(key, on_sample, history=True)
