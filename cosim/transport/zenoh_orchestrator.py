"""The master clock of a run over Zenoh: release a tick, collect every record, hand them on.

Start-up handshake: each agent declares its subscribers, then its liveliness token, and sends a
READY frame on its record key once its neighbours' and the orchestrator's tokens are visible.
The orchestrator declares its own subscribers before its token, and releases tick 0 only when
every agent is both alive and ready, so no clock or edge message is sent into the void.

While a tick is out, liveliness tells a dead agent at once (its session's links close) and the
deadline tells a live but silent one. Its neighbours, waiting for its message, are silent too:
a status query then tells the stuck agent from those only waiting for it. Either way the other
agents are sent stop with the reason so they exit, and the fault is raised naming the agent and
the tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack

import zenoh

from cosim.errors import RunFault
from cosim.transport import frames
from cosim.transport.keys import RunKeys
from cosim.transport.protocol import (
    COMPLETED,
    READY_TICK,
    AgentStatus,
    EventKind,
    Mailbox,
    TickInbox,
    blame_silent,
    name_list,
)
from cosim.transport.zenoh_session import (
    ZenohSettings,
    check_prefix,
    declare_lockstep_publisher,
    open_session,
    status_key,
    statuses_key,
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
    ) -> None:
        check_prefix(keys, settings)
        vessels = tuple(vessel_ids)
        if not vessels or len(set(vessels)) != len(vessels):
            raise ValueError(f"vessel ids must be unique and at least one: {list(vessels)}")
        self.vessels = vessels
        self.keys = keys
        self.settings = settings
        self.deadline = deadline
        self.start_timeout = start_timeout
        self.mailbox = Mailbox() if mailbox is None else mailbox
        self._stack = ExitStack()
        self._loop: _Clock | None = None

    def __enter__(self) -> ZenohOrchestrator:
        keys, mailbox = self.keys, self.mailbox
        with ExitStack() as stack:
            session = stack.enter_context(open_session(self.settings))
            for vessel in self.vessels:
                stack.enter_context(subscribe_frames(session, keys.record(vessel), mailbox, EventKind.FRAME, vessel))
            stack.enter_context(subscribe_liveliness(session, keys.agents_alive, mailbox))
            clock = declare_lockstep_publisher(session, keys.clock)
            stack.enter_context(session.liveliness().declare_token(keys.orchestrator_alive))
            self._loop = _Clock(self.vessels, keys, mailbox, clock, lambda: _ask_statuses(session, keys, self.vessels))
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
        self._clock().await_ready(self.start_timeout)

    def release(self, tick: int) -> None:
        self._clock().clock.put(frames.pack(tick))

    def collect(self, tick: int) -> dict[str, bytes]:
        return self._clock().collect(tick, self.deadline)

    def _clock(self) -> _Clock:
        if self._loop is None:
            raise RuntimeError("the orchestrator is used outside its `with` block")
        return self._loop


def _ask_statuses(session: zenoh.Session, keys: RunKeys, vessels: tuple[str, ...]) -> dict[str, AgentStatus]:
    """Every answering agent's status; one that is stopped or hung does not answer."""
    vessel_of_key = {status_key(keys, v): v for v in vessels}
    statuses = {}
    replies = session.get(statuses_key(keys), target=zenoh.QueryTarget.ALL, timeout=STATUS_QUERY_TIMEOUT)
    for reply in replies:
        if reply.ok is not None and (vessel := vessel_of_key.get(str(reply.ok.key_expr))) is not None:
            statuses[vessel] = AgentStatus.from_bytes(reply.ok.payload.to_bytes())
    return statuses


class _Clock:
    def __init__(
        self,
        vessels: tuple[str, ...],
        keys: RunKeys,
        mailbox: Mailbox,
        clock: zenoh.Publisher,
        ask_statuses: Callable[[], dict[str, AgentStatus]],
    ) -> None:
        self.vessels = vessels
        self.mailbox = mailbox
        self.clock = clock
        self.ask_statuses = ask_statuses
        self.vessel_of_token = {keys.agent_alive(v): v for v in vessels}
        self.inbox = TickInbox(vessels)
        self.alive: set[str] = set()
        self.ready: set[str] = set()

    def await_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while len(self.ready & self.alive) < len(self.vessels):
            event = self.mailbox.next(deadline)
            if event is None:
                waiting = [v for v in self.vessels if v not in self.ready or v not in self.alive]
                raise _AgentFault(f"{name_list(waiting)} not ready within {timeout} s ({self._start_detail(waiting)})",
                                  waiting)
            if event.kind is EventKind.FRAME:
                tick, _ = frames.unpack(event.data)
                if tick == READY_TICK:
                    self.ready.add(event.source)
            elif event.kind is EventKind.EXITED:
                raise _AgentFault(event.data.decode("utf-8", errors="replace"), [event.source])
            elif self._liveliness(event.kind, event.source) == "died":
                vessel = self.vessel_of_token[event.source]
                raise _AgentFault(f"agent {vessel} died during start-up (liveliness lost)", [vessel])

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
                if record_tick != READY_TICK:
                    self.inbox.offer(event.source, record_tick, payload)
            elif event.kind is EventKind.EXITED:
                raise _AgentFault(f"{event.data.decode('utf-8', errors='replace')} (at tick {tick})", [event.source])
            elif self._liveliness(event.kind, event.source) == "died":
                vessel = self.vessel_of_token[event.source]
                raise _AgentFault(f"agent {vessel} died at tick {tick} (liveliness lost)", [vessel])
        records = self.inbox.take(tick)
        return {vessel: records[vessel] for vessel in self.vessels}

    def _liveliness(self, kind: EventKind, token: str) -> str | None:
        """Track the tokens of this run's agents; 'died' when one of them disappears."""
        vessel = self.vessel_of_token.get(token)
        if vessel is None:
            return None
        if kind is EventKind.ALIVE:
            self.alive.add(vessel)
            return "alive"
        if kind is EventKind.GONE and vessel in self.alive:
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
            self._liveliness(event.kind, event.source)
