"""Explicit Zenoh configuration for one process of a run, a session that closes with its block,
and the few declarations both ends of the lockstep protocol make.

Nothing is left to Zenoh's defaults that could make a run reach beyond what it was told:
listening and connecting endpoints are exactly the ones given, multicast scouting is off
unless asked for, and peers find each other only by gossip through the sessions they were
told to connect to.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Literal

import zenoh

from cosim.errors import RunFault
from cosim.transport.keys import RunKeys
from cosim.transport.protocol import Event, EventKind, Mailbox

ZenohMode = Literal["peer", "client", "router"]
MODES: tuple[ZenohMode, ...] = ("peer", "client", "router")

# How often a session retries an endpoint that is not up yet (the orchestrator may start last).
_RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}


@dataclass
class ZenohSettings:
    """Where one process listens, whom it connects to, and the key prefix of its runs."""

    mode: ZenohMode = "peer"
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    multicast_scouting: bool = False
    prefix: str = "cosim"
    connect_timeout: float = 30.0  # seconds a client keeps retrying its router before giving up

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"zenoh mode {self.mode!r} is not one of {', '.join(MODES)}")
        if self.mode == "client" and not self.connect and not self.multicast_scouting:
            raise ValueError("a zenoh client needs a router endpoint in `connect` (multicast scouting is off)")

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
    gossip = settings.mode in ("peer", "router")
    put("scouting/gossip/enabled", gossip)
    if gossip:
        put("scouting/gossip/multihop", False)
        put("scouting/gossip/autoconnect", {"router": [], "peer": ["router", "peer"]})
    return config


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
        raise RunFault(
            f"cannot open a zenoh {settings.mode} session (listen {settings.listen}, "
            f"connect {settings.connect}): {cause}"
        ) from None
    with session:
        yield session


def status_key(keys: RunKeys, vessel: str) -> str:
    """Where agent `vessel` answers status queries (the orchestrator asks when a record is late)."""
    return f"{keys.root}/status/{vessel}"


def statuses_key(keys: RunKeys) -> str:
    return f"{keys.root}/status/*"


def declare_lockstep_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """Lockstep messages are never dropped under load (it would stall the barrier) and are
    sent at once rather than batched (each tick waits on them)."""
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)


def subscribe_frames(
    session: zenoh.Session, key: str, mailbox: Mailbox, kind: EventKind, source: str
) -> zenoh.Subscriber:
    """Post every sample on `key` to the mailbox as (kind, source, payload bytes)."""

    def on_sample(sample: zenoh.Sample) -> None:
        mailbox.post(Event(kind, source, sample.payload.to_bytes()))

    return session.declare_subscriber(key, on_sample)


def subscribe_liveliness(session: zenoh.Session, key: str, mailbox: Mailbox) -> zenoh.Subscriber:
    """Post ALIVE/GONE events for tokens matching `key`, including those already alive."""

    def on_sample(sample: zenoh.Sample) -> None:
        kind = EventKind.ALIVE if sample.kind == zenoh.SampleKind.PUT else EventKind.GONE
        mailbox.post(Event(kind, str(sample.key_expr), b""))

    return session.liveliness().declare_subscriber(key, on_sample, history=True)
