"""Runs one StepAgent against the lockstep protocol over Zenoh.

Start-up is gated on liveliness so that no message is sent before its receiver can hear it:
the agent declares its subscribers, then its token; it reports ready only once the tokens of
all its neighbours and of the orchestrator are visible (a token is declared after its owner's
subscribers, so seeing it means those subscribers are known here too).

The tokens also name their sessions: every frame the agent takes must come from the session of
its sender's token and be the only one for its tick (`cosim.transport.sources`). An intrusion
is reported to the orchestrator on the agent's record key before the agent stops, so the run
fails naming the key and the intruder's session.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import ExitStack
from typing import NoReturn

import zenoh

from cosim.errors import RunFault
from cosim.transport import frames
from cosim.transport.keys import RunKeys
from cosim.transport.links import LinkPlan
from cosim.transport.lockstep import AgentCycle
from cosim.transport.protocol import (
    COMPLETED,
    FAULT_TICK,
    READY_TICK,
    AgentStatus,
    Event,
    EventKind,
    Mailbox,
    Offer,
    Phase,
    StepAgent,
)
from cosim.transport.sources import ORCHESTRATOR_ROLE, Intrusion, Sessions, second_frame
from cosim.transport.zenoh_session import (
    TLS_REFUSAL_HINT,
    LockstepPublisher,
    ZenohSettings,
    check_prefix,
    declare_lockstep_publisher,
    open_session,
    session_id,
    subscribe_frames,
    subscribe_liveliness,
)

# After the orchestrator's token vanishes, how long a stop it sent just before may still be in
# flight (it travels on another subscriber than the liveliness news).
_STOP_GRACE = 0.5

# After reporting an intrusion, how long to wait for the orchestrator's stop before leaving (so
# the report is not overtaken by the news of this agent's token going).
_REPORT_GRACE = 2.0


class _Stopped(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def run_agent(
    agent: StepAgent,
    keys: RunKeys,
    settings: ZenohSettings,
    *,
    start_timeout: float = 30.0,
    tick_timeout: float = 30.0,
    ticks: int | None = None,
    links: LinkPlan | None = None,
) -> int:
    """Step `agent` on the orchestrator's clock until stop; return the number of ticks stepped.
    `links`: the run's link models, applied by the agent's `AgentCycle`.

    With `ticks` (the run's length) the agent's calls are exactly the in-process ones: after the
    last tick's record it only waits for stop. Without, it computes each next tick ahead of its
    clock until told to stop (for agents that do not know the run's length).

    Raises RunFault if start-up does not complete within `start_timeout`, if the orchestrator
    disappears, if no clock or neighbour message arrives within `tick_timeout`, or if the
    orchestrator stops the run for a fault.
    """
    check_prefix(keys, settings)
    me = agent.vessel_id
    mailbox = Mailbox()
    with open_session(settings) as session, ExitStack() as declared:
        for source in agent.in_neighbours:
            declared.enter_context(
                subscribe_frames(session, keys.edge(source, me), mailbox, EventKind.FRAME, source)
            )
        declared.enter_context(subscribe_frames(session, keys.clock, mailbox, EventKind.CLOCK, ORCHESTRATOR_ROLE))
        # Exactly the tokens it needs (its neighbours' and the orchestrator's): what the
        # access control of a TLS run lets it see.
        for neighbour in sorted(set(agent.in_neighbours) | set(agent.out_neighbours)):
            declared.enter_context(subscribe_liveliness(session, keys.agent_alive_any(neighbour), mailbox))
        declared.enter_context(subscribe_liveliness(session, keys.orchestrator_alive_any, mailbox))
        edges = {target: declare_lockstep_publisher(session, keys.edge(me, target)) for target in agent.out_neighbours}
        record = declare_lockstep_publisher(session, keys.record(me))
        loop = _AgentLoop(agent, keys, mailbox, edges, record, links)
        if settings.mode == "client":
            loop.unreachable = lambda: _unreachable(session, settings)
        declared.enter_context(session.declare_queryable(keys.status(me), loop.answer_status))
        declared.enter_context(session.liveliness().declare_token(keys.agent_alive(me, session_id(session))))
        return loop.run(start_timeout, tick_timeout, ticks)


def _unreachable(session: zenoh.Session, settings: ZenohSettings) -> str | None:
    """Why a client sees nobody: it has no session with any router at all."""
    if list(session.info.routers_zid()):
        return None
    hint = f": {TLS_REFUSAL_HINT}" if settings.secure else ""
    return f"not connected to the orchestrator at {', '.join(settings.connect)}{hint}"


class _AgentLoop:
    def __init__(
        self,
        agent: StepAgent,
        keys: RunKeys,
        mailbox: Mailbox,
        edges: dict[str, LockstepPublisher],
        record: LockstepPublisher,
        links: LinkPlan | None = None,
    ) -> None:
        self.agent = agent
        self.me = agent.vessel_id
        self.keys = keys
        self.mailbox = mailbox
        self.edges = edges
        self.record = record
        self.cycle = AgentCycle(agent, links)
        self.sessions = Sessions()
        self.in_keys = {source: keys.edge(source, self.me) for source in agent.in_neighbours}
        self.latest_clock = -1
        self.tick = 0
        # (tick, phase, whom it waits for): replaced whole, read by the query thread. A plain
        # tuple, as it changes three times a tick; the AgentStatus is made only when asked for.
        self.where: tuple[int, Phase, tuple[str, ...]] = (0, Phase.START, ())
        self.unreachable: Callable[[], str | None] = lambda: None

    def answer_status(self, query: zenoh.Query) -> None:
        query.reply(self.keys.status(self.me), AgentStatus(*self.where).to_bytes())

    def run(self, start_timeout: float, tick_timeout: float, ticks: int | None) -> int:
        try:
            return self._run(start_timeout, tick_timeout, ticks)
        except Intrusion as intrusion:
            reason = f"agent {self.me}: {intrusion}"
            self.record.put(frames.pack(FAULT_TICK, reason.encode()))
            self._await_stop_after_report()
            raise Intrusion(reason) from None

    def _await_stop_after_report(self) -> None:
        deadline = time.monotonic() + _REPORT_GRACE
        while (event := self.mailbox.next(deadline)) is not None:
            if event.kind is EventKind.CLOCK and frames.unpack(event.data)[0] == frames.STOP_TICK:
                return

    def _run(self, start_timeout: float, tick_timeout: float, ticks: int | None) -> int:
        try:
            self._await_start(start_timeout)
            self.record.put(frames.pack(READY_TICK))
            self._await_clock(0, start_timeout)
            self._send(0, self.cycle.first_message())
            while ticks is None or self.tick < ticks:
                record = self._compute(self.tick, tick_timeout)
                # Lockstep: a tick's record leaves only on that tick's clock. Computing it first
                # (the neighbours' messages are usually in before the clock) keeps the step's
                # arithmetic off the clock's critical path; the result is the same either way.
                self._await_clock(self.tick, tick_timeout)
                self.record.put(frames.pack(self.tick, record))
                if ticks is None or self.tick + 1 < ticks:
                    self._send(self.tick + 1, self.cycle.finish(self.tick))
                self.tick += 1
            self._await_stop(tick_timeout)
        except _Stopped as stop:
            if stop.reason == COMPLETED:
                return self.tick
            raise RunFault(
                f"agent {self.me}: run stopped by the orchestrator at tick {self.tick}: {stop.reason}"
            ) from None

    def _await_start(self, timeout: float) -> None:
        neighbours = sorted(set(self.agent.in_neighbours) | set(self.agent.out_neighbours))
        needed = {n: n for n in neighbours}
        needed[ORCHESTRATOR_ROLE] = "the orchestrator"
        deadline = time.monotonic() + timeout
        while absent := tuple(label for name, label in needed.items() if name not in self.sessions):
            self.where = (0, Phase.START, absent)
            if not self._handle_next(deadline):
                why = self.unreachable()
                raise RunFault(
                    f"agent {self.me}: start-up timed out after {timeout} s: "
                    + (why if why else f"no liveliness from {', '.join(absent)}")
                )

    def _await_stop(self, timeout: float) -> NoReturn:
        """After the last tick: nothing more to compute; the orchestrator's stop ends the run."""
        self.where = (self.tick, Phase.CLOCK, ())
        deadline = time.monotonic() + timeout
        while self._handle_next(deadline):
            pass
        raise RunFault(f"agent {self.me}: no stop from the orchestrator within {timeout} s after the last tick")

    def _await_clock(self, tick: int, timeout: float) -> None:
        self.where = (tick, Phase.CLOCK, ())
        deadline = time.monotonic() + timeout
        while self.latest_clock < tick:
            if not self._handle_next(deadline):
                raise RunFault(f"agent {self.me}: no clock for tick {tick} from the orchestrator within {timeout} s")
        if self.latest_clock > tick:
            raise RunFault(f"agent {self.me}: clock jumped to tick {self.latest_clock} while at tick {tick}")

    def _send(self, tick: int, frame: bytes) -> None:
        for target in self.cycle.targets(tick):
            self.edges[target].put(frame)

    def _compute(self, tick: int, timeout: float) -> bytes:
        """The record of tick `tick`, from every in-neighbour's message of that tick."""
        deadline = time.monotonic() + timeout
        while missing := self.cycle.missing(tick):
            self.where = (tick, Phase.MESSAGES, missing)
            if not self._handle_next(deadline):
                raise RunFault(
                    f"agent {self.me}: no message from {', '.join(missing)} for tick {tick} within {timeout} s"
                )
        self.where = (tick, Phase.STEPPING, ())
        return self.cycle.step(tick)

    def _handle_next(self, deadline: float) -> bool:
        """Handle one event; False once the deadline passed without any."""
        event = self.mailbox.next(deadline)
        if event is None:
            return False
        self._handle(event)
        return True

    def _handle(self, event: Event) -> None:
        if event.kind is EventKind.FRAME:
            source = event.source
            if not self.sessions.is_from(source, event.origin):
                self.sessions.check(source, self.in_keys[source], frames.unpack(event.data)[0], event.origin)
            if self.cycle.offer(source, event.data) is not Offer.KEPT:
                raise second_frame(self.in_keys[source], frames.unpack(event.data)[0], event.origin, source)
        elif event.kind is EventKind.CLOCK:
            tick, payload = frames.unpack(event.data)
            if not self.sessions.is_from(ORCHESTRATOR_ROLE, event.origin):
                self.sessions.check(ORCHESTRATOR_ROLE, self.keys.clock, tick, event.origin)
            if tick == frames.STOP_TICK:
                raise _Stopped(payload.decode("utf-8", errors="replace"))
            if tick != self.latest_clock + 1:  # the clock releases every tick once, in order
                raise second_frame(self.keys.clock, tick, event.origin, ORCHESTRATOR_ROLE)
            self.latest_clock = tick
        elif event.kind in (EventKind.ALIVE, EventKind.GONE):
            owner = self.keys.token_owner(event.source)
            if owner is None:
                return
            name, session = owner
            if event.kind is EventKind.ALIVE:
                self.sessions.alive(name, session)
            elif self.sessions.gone(name, session) and name == ORCHESTRATOR_ROLE:
                self._orchestrator_lost(session.encode())

    def _orchestrator_lost(self, session: bytes) -> None:
        """Take a stop (from the orchestrator's session) that raced the liveliness news;
        otherwise the run has lost its clock."""
        grace = time.monotonic() + _STOP_GRACE
        while (event := self.mailbox.next(grace)) is not None:
            if event.kind is EventKind.CLOCK and event.origin == session:
                tick, payload = frames.unpack(event.data)
                if tick == frames.STOP_TICK:
                    raise _Stopped(payload.decode("utf-8", errors="replace"))
        raise RunFault(f"agent {self.me}: orchestrator lost at tick {self.tick} (liveliness token gone)")
