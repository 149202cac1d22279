"""The master clock of a run over Zenoh: release a tick, collect every record, hand them on.

Start-up handshake: each agent declares its subscribers, then its liveliness token, and sends a
READY frame on its record key once its neighbours' and the orchestrator's tokens are visible.
The orchestrator declares its own subscribers before its token, and releases tick 0 only when
every agent is both alive and ready, so no clock or edge message is sent into the void.

Every agent's token names its session; a record must come from that session and be the only
one for its tick, and a second session claiming an agent is an intrusion (see
`cosim.transport.sources`). An agent that saw an intruder reports it on its record key, and the
run fails naming it. With TLS the orchestrator is the run's router: it also tells which
certificate each session connected with, checks every agent's token against it, and reports
sessions holding a certificate that is no participant's or that another session holds too (the
access control confines them; Zenoh itself reports nothing it denies).

While a tick is out, liveliness tells a dead agent at once (its session's links close) and the
deadline tells a live but silent one. Its neighbours, waiting for its message, are silent too:
a status query then tells the stuck agent from those only waiting for it. Either way the other
agents are sent stop with the reason so they exit, and the fault is raised naming the agent and
the tick.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import replace

import zenoh

from cosim.errors import RunFault
from cosim.security.access_control import access_control
from cosim.security.certificates import ORCHESTRATOR
from cosim.transport import frames
from cosim.transport.keys import RunKeys
from cosim.transport.protocol import (
    COMPLETED,
    FAULT_TICK,
    READY_TICK,
    AgentStatus,
    Event,
    EventKind,
    Mailbox,
    Offer,
    TickInbox,
    blame_silent,
    name_list,
)
from cosim.transport.sources import Intrusion, Sessions, second_frame
from cosim.transport.zenoh_session import (
    LockstepPublisher,
    ZenohSettings,
    check_prefix,
    declare_lockstep_publisher,
    open_session,
    session_id,
    subscribe_frames,
    subscribe_liveliness,
)

# How long the agents of a late tick have to say what they are waiting for.
STATUS_QUERY_TIMEOUT = 1.0

# How long, after sending stop, to wait for the agents to leave before closing the session
# (closing at once could lose the stop on its way out).
DEPARTURE_GRACE = 3.0


class _AgentFault(RunFault):
    """A fault some agents are to blame for; they are not waited for on the way out."""

    def __init__(self, message: str, culprits: Sequence[str]) -> None:
        super().__init__(message)
        self.culprits = frozenset(culprits)


class _IntrusionFault(_AgentFault, Intrusion):
    """An intrusion, seen here or reported by an agent."""


def print_notice(notice: str) -> None:
    print(f"cosim: warning: {notice}", file=sys.stderr, flush=True)


class _Certificates:
    """Which certificate each connected session presented (a TLS router's links tell), and a
    notice for every session whose certificate is no agent's of this run, or is an agent's whose
    token another session holds. The access control confines such sessions; Zenoh reports
    nothing it denies, so these notices are how a run tells of them."""

    def __init__(self, session: zenoh.Session, vessels: Sequence[str], notice: Callable[[str], None]) -> None:
        self._session = session
        self._vessels = frozenset(vessels)
        self._notice = notice
        self._holders: dict[str, str] = {}  # session id -> common name, of open links
        self._told: set[str] = set()
        self._lock = threading.Lock()
        self.agent_session: Callable[[str], str | None] = lambda name: None

    def common_name(self, session: str) -> str | None:
        """The common name of the certificate `session` connected with (None: not connected here)."""
        for link in self._session.info.links():
            if str(link.zid) == session:
                return link.auth_identifier
        return None

    def on_link(self, event: zenoh.LinkEvent) -> None:
        link = event.link
        session, name = str(link.zid), link.auth_identifier or ""
        with self._lock:
            if event.kind != zenoh.SampleKind.PUT:
                self._holders.pop(session, None)
                return
            self._holders[session] = name
        if name not in self._vessels:
            whose = "the orchestrator's own certificate" if name == ORCHESTRATOR else f"the certificate of {name!r}"
            self._tell(session, f"session {session} connected with {whose}, which no agent of this run holds: "
                                "the access control denies it everything")
        else:
            self.token_bound(name)

    def token_bound(self, name: str) -> None:
        """`name`'s token is bound to its session: any other holder of its certificate is told of."""
        agent = self.agent_session(name)
        if agent is None:
            return
        with self._lock:
            others = sorted(s for s, n in self._holders.items() if n == name and s != agent)
        for other in others:
            self._tell(other, f"session {other} holds the certificate of {name}, whose agent is session {agent}: "
                              f"the access control confines it to {name}'s keys, and a frame it sends there stops the run")

    def _tell(self, session: str, notice: str) -> None:
        with self._lock:
            if session in self._told:
                return
            self._told.add(session)
        self._notice(notice)


class ZenohOrchestrator:
    """The orchestrator's end of a run over Zenoh, as a `Transport` in a `with` block.

    Leaving the block sends stop to the agents: "completed" after a clean run, the fault's
    reason otherwise (sparing the culprits the wait). Whoever supervises agent processes posts an
    EXITED event to the `mailbox` when one ends, so it is named at once, in its own words.
    """

    def __init__(
        self,
        vessel_ids: Sequence[str],
        keys: RunKeys,
        settings: ZenohSettings,
        *,
        deadline: float = 10.0,
        start_timeout: float = 30.0,
        mailbox: Mailbox | None = None,
        on_notice: Callable[[str], None] = print_notice,
        edges: Sequence[tuple[str, str]] | None = None,
    ) -> None:
        check_prefix(keys, settings)
        vessels = tuple(vessel_ids)
        if not vessels or len(set(vessels)) != len(vessels):
            raise ValueError(f"vessel ids must be unique and at least one: {list(vessels)}")
        if settings.secure and settings.access_control is None:
            # The access control is the run's graph, so it is made here, from the edges the agents use.
            if settings.mode != "router" or edges is None:
                raise ValueError("the orchestrator of a run with TLS is its router, and needs the run's edges")
            settings = replace(settings, access_control=access_control(keys, vessels, edges))
        self.vessels = vessels
        self.keys = keys
        self.settings = settings
        self.deadline = deadline
        self.start_timeout = start_timeout
        self.mailbox = Mailbox() if mailbox is None else mailbox
        self.notices: list[str] = []
        self._on_notice = on_notice
        self._stack = ExitStack()
        self._loop: _Clock | None = None
        self._strangers: Callable[[], list[str]] = list

    def _notice(self, notice: str) -> None:
        self.notices.append(notice)
        self._on_notice(notice)

    def __enter__(self) -> ZenohOrchestrator:
        keys, mailbox = self.keys, self.mailbox
        with ExitStack() as stack:
            session = stack.enter_context(open_session(self.settings))
            certificates = None
            if self.settings.secure:
                certificates = _Certificates(session, self.vessels, self._notice)
                stack.enter_context(session.info.declare_link_events_listener(certificates.on_link, history=True))
            for vessel in self.vessels:
                stack.enter_context(subscribe_frames(session, keys.record(vessel), mailbox, EventKind.FRAME, vessel))
            stack.enter_context(subscribe_liveliness(session, keys.agents_alive, mailbox))
            clock = declare_lockstep_publisher(session, keys.clock)
            stack.enter_context(session.liveliness().declare_token(keys.orchestrator_alive(session_id(session))))
            if certificates is None:
                sessions = Sessions()
            else:
                sessions = Sessions(certificates.common_name, on_bound=certificates.token_bound)
                certificates.agent_session = sessions.of
            self._loop = _Clock(
                self.vessels, keys, mailbox, clock, lambda: _ask_statuses(session, keys, self.vessels), sessions
            )
            self._strangers = lambda: _strangers(session, sessions)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: object) -> None:
        with self._stack:
            if self._loop is not None:
                if error is None:
                    self._loop.stop(COMPLETED, spare=frozenset())
                else:
                    reason = str(error) if isinstance(error, RunFault) else f"orchestrator failed: {error!r}"
                    culprits = error.culprits if isinstance(error, _AgentFault) else frozenset()
                    self._loop.stop(reason, spare=culprits)

    def start(self) -> None:
        try:
            self._clock().await_ready(self.start_timeout)
        except _IntrusionFault as fault:
            raise self._naming_strangers(fault) from None

    def release(self, tick: int) -> None:
        self._clock().clock.put(frames.pack(tick))

    def collect(self, tick: int) -> dict[str, bytes]:
        try:
            return self._clock().collect(tick, self.deadline)
        except _IntrusionFault as fault:
            raise self._naming_strangers(fault) from None

    def _naming_strangers(self, fault: _IntrusionFault) -> _IntrusionFault:
        """The fault, naming the sessions connected here that are no agent's: an intruder that
        gives no id (or another's) in its frames is among them when it joined through here."""
        strangers = self._strangers()
        if not strangers:
            return fault
        return _IntrusionFault(f"{fault}; connected to the orchestrator and no agent: {', '.join(strangers)}",
                               fault.culprits)

    def sessions(self) -> dict[str, str]:
        """The Zenoh session id of each vessel's agent (in vessel order), as its token named it:
        every record, and every edge message its neighbours took, came from that session."""
        sessions = self._clock().sessions.by_name()
        return {vessel: sessions[vessel] for vessel in self.vessels if vessel in sessions}

    def _clock(self) -> _Clock:
        if self._loop is None:
            raise RuntimeError("the orchestrator is used outside its `with` block")
        return self._loop


def _ask_statuses(session: zenoh.Session, keys: RunKeys, vessels: tuple[str, ...]) -> dict[str, AgentStatus]:
    """Every answering agent's status; one that is stopped or hung does not answer. One query
    per agent, all out at once (the access control of a TLS run lets each agent see only its own)."""
    statuses = {}
    pending = {v: session.get(keys.status(v), target=zenoh.QueryTarget.ALL, timeout=STATUS_QUERY_TIMEOUT) for v in vessels}
    for vessel, replies in pending.items():
        for reply in replies:
            if reply.ok is not None and str(reply.ok.key_expr) == keys.status(vessel):
                statuses[vessel] = AgentStatus.from_bytes(reply.ok.payload.to_bytes())
    return statuses


def _strangers(session: zenoh.Session, sessions: Sessions) -> list[str]:
    """The sessions linked to this one that hold no agent's token, with their certificate's name."""
    agents = set(sessions.by_name().values())
    found = {}
    for link in session.info.links():
        zid = str(link.zid)
        if zid not in agents:
            found[zid] = f"session {zid}" + (f" (certificate of {link.auth_identifier!r})" if link.auth_identifier else "")
    return [found[zid] for zid in sorted(found)]


class _Clock:
    def __init__(
        self,
        vessels: tuple[str, ...],
        keys: RunKeys,
        mailbox: Mailbox,
        clock: LockstepPublisher,
        ask_statuses: Callable[[], dict[str, AgentStatus]],
        sessions: Sessions,
    ) -> None:
        self.vessels = vessels
        self.keys = keys
        self.mailbox = mailbox
        self.clock = clock
        self.ask_statuses = ask_statuses
        self.sessions = sessions
        self.record_keys = {v: keys.record(v) for v in vessels}
        self.inbox = TickInbox(vessels)
        self.alive: set[str] = set()
        self.ready: dict[str, bytes] = {}  # vessel -> the session its READY came from

    def await_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while len(self.ready.keys() & self.alive) < len(self.vessels):
            event = self.mailbox.next(deadline)
            if event is None:
                waiting = [v for v in self.vessels if v not in self.ready or v not in self.alive]
                raise _AgentFault(f"{name_list(waiting)} not ready within {timeout} s ({self._start_detail(waiting)})",
                                  waiting)
            if event.kind is EventKind.FRAME:
                tick, payload = frames.unpack(event.data)
                if tick == READY_TICK:
                    self.ready.setdefault(event.source, event.origin)
                    if event.source in self.sessions:
                        self._check_origin(event, tick)
                elif tick == FAULT_TICK:
                    self._reported(event, payload)
                else:
                    raise _IntrusionFault(
                        f"intruder on {self.record_keys[event.source]}: a record for tick {tick} before the run "
                        f"started, from {event.origin.decode(errors='replace') or 'a session that gives no id'}",
                        [])
            elif event.kind is EventKind.EXITED:
                raise _AgentFault(event.data.decode("utf-8", errors="replace"), [event.source])
            elif self._liveliness(event.kind, event.source) == "died":
                vessel = self.keys.token_owner(event.source)[0]
                raise _AgentFault(f"agent {vessel} died during start-up (liveliness lost)", [vessel])
        for vessel in self.vessels:  # READYs that came in before their agent's token
            self._check_origin(Event(EventKind.FRAME, vessel, b"", self.ready[vessel]), READY_TICK)

    def _check_origin(self, event: Event, tick: int) -> None:
        if not self.sessions.is_from(event.source, event.origin):
            try:
                self.sessions.check(event.source, self.record_keys[event.source], tick, event.origin)
            except Intrusion as intrusion:
                raise _IntrusionFault(str(intrusion), []) from None

    def _reported(self, event: Event, payload: bytes) -> None:
        """An agent reports the fault it stops for (an intruder it saw)."""
        self._check_origin(event, FAULT_TICK)
        raise _IntrusionFault(payload.decode("utf-8", errors="replace"), [event.source])

    def _start_detail(self, waiting: list[str]) -> str:
        """Which agents are not even alive, and what the alive ones still wait for."""
        absent = [v for v in waiting if v not in self.alive]
        parts = [f"not alive: {', '.join(absent)}"] if absent else []
        statuses = self.ask_statuses() if len(absent) < len(waiting) else {}
        for vessel in waiting:
            status = statuses.get(vessel)
            if vessel in self.alive and status is not None and status.missing:
                parts.append(f"{vessel} sees no liveliness of {', '.join(status.missing)}")
        return "; ".join(parts) or "alive but not ready"

    def collect(self, tick: int, timeout: float) -> dict[str, bytes]:
        deadline = time.monotonic() + timeout
        while not self.inbox.is_complete(tick):
            event = self.mailbox.next(deadline)
            if event is None:
                silent = blame_silent(self.inbox.missing(tick), self.ask_statuses(), tick)
                raise _AgentFault(f"{name_list(silent)} sent no record for tick {tick} within {timeout} s", silent)
            if event.kind is EventKind.FRAME:
                record_tick, payload = frames.unpack(event.data)
                self._check_origin(event, record_tick)
                if record_tick == FAULT_TICK:
                    self._reported(event, payload)
                if self.inbox.offer(event.source, record_tick, payload) is not Offer.KEPT:
                    intrusion = second_frame(self.record_keys[event.source], record_tick, event.origin, event.source)
                    raise _IntrusionFault(str(intrusion), [])
            elif event.kind is EventKind.EXITED:
                raise _AgentFault(f"{event.data.decode('utf-8', errors='replace')} (at tick {tick})", [event.source])
            elif self._liveliness(event.kind, event.source) == "died":
                vessel = self.keys.token_owner(event.source)[0]
                raise _AgentFault(f"agent {vessel} died at tick {tick} (liveliness lost)", [vessel])
        records = self.inbox.take(tick)
        return {vessel: records[vessel] for vessel in self.vessels}

    def _liveliness(self, kind: EventKind, token: str) -> str | None:
        """Track the tokens of this run's agents; 'died' when one of them disappears."""
        owner = self.keys.token_owner(token)
        if owner is None or owner[0] not in self.record_keys:
            return None
        vessel, session = owner
        if kind is EventKind.ALIVE:
            try:
                self.sessions.alive(vessel, session)
            except Intrusion as intrusion:
                raise _IntrusionFault(str(intrusion), []) from None
            self.alive.add(vessel)
            return "alive"
        if kind is EventKind.GONE and self.sessions.gone(vessel, session) and vessel in self.alive:
            self.alive.discard(vessel)
            return "died"
        return None

    def stop(self, reason: str, *, spare: frozenset[str]) -> None:
        """Send stop, then give the agents (bar the culprits) a bounded moment to leave."""
        self.clock.put(frames.pack(frames.STOP_TICK, reason.encode("utf-8")))
        deadline = time.monotonic() + DEPARTURE_GRACE
        while self.alive - spare:
            event = self.mailbox.next(deadline)
            if event is None:
                return
            with contextlib.suppress(Intrusion):  # the run is over: only who leaves matters now
                self._liveliness(event.kind, event.source)
