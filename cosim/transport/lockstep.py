"""The lockstep tick loop, written once for every transport.

Per tick k each agent's calls come in one order, whatever carries the messages: message k, step k
(once it holds every in-neighbour's message of tick k), advance k, message k + 1. The
orchestrator's side is `drive`: release tick k, collect every record of k, release k + 1 before
handing k's records to the log, so the agents step their plants while the log is written.
Nothing depends on timing, so every transport gives the same bytes.

With link models (`links`, the scenario's `links:` section) the cycle applies them on both ends:
a sender sends each tick's message only to the out-neighbours whose link delivers it
(`targets`), and a receiver's step waits only for the messages due at its tick and hands the
agent each in-neighbour's newest delivered message with its age (`cosim.transport.links`). The
model is a function of (seed, edge, tick) alone, so a real network only changes the timing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from cosim.transport import frames
from cosim.transport.links import LinkedInbox, LinkPlan
from cosim.transport.protocol import Offer, StepAgent, TickInbox


class AgentCycle:
    """One agent's side of the protocol: frames from in-neighbours filed by tick, calls in order."""

    def __init__(self, agent: StepAgent, links: LinkPlan | None = None) -> None:
        self.agent = agent
        self.links = links
        me = agent.vessel_id
        self.inbox: TickInbox | LinkedInbox
        if links is None:
            self.inbox = TickInbox(agent.in_neighbours)
            self._out = None
        else:
            self.inbox = LinkedInbox({source: links.edge(source, me) for source in agent.in_neighbours})
            self._out = {target: links.edge(me, target) for target in agent.out_neighbours}

    def first_message(self) -> bytes:
        """The framed message of tick 0, for every out-neighbour `targets(0)` names."""
        return frames.pack(0, self.agent.message(0))

    def message(self, tick: int) -> bytes:
        """The unframed message of `tick`, having advanced over tick - 1 first (tick > 0): what
        `first_message` and `finish` frame, for a transport that carries the tick beside it."""
        if tick:
            self.agent.advance(tick - 1)
        return self.agent.message(tick)

    def targets(self, tick: int) -> tuple[str, ...]:
        """The out-neighbours the message of `tick` goes to: all of them, or with link models
        those whose link does not drop it."""
        if self._out is None:
            return self.agent.out_neighbours
        return tuple(target for target, link in self._out.items() if not link.dropped(tick))

    def offer(self, source: str, frame: bytes) -> Offer:
        tick, payload = frames.unpack(frame)
        return self.inbox.offer(source, tick, payload)

    def deliver(self, source: str, tick: int, payload: bytes) -> Offer:
        """`offer` of a message whose tick travels beside it (`message`)."""
        return self.inbox.offer(source, tick, payload)

    def missing(self, tick: int) -> tuple[str, ...]:
        return self.inbox.missing(tick)

    def step(self, tick: int) -> bytes:
        """The record of `tick`, from every in-neighbour's message of that tick (with link
        models: the newest each has delivered by then, and its age)."""
        inbox = self.inbox
        if isinstance(inbox, TickInbox):
            return self.agent.step(tick, inbox.take(tick))
        held = inbox.take(tick)
        payloads = {source: h.payload for source, h in held.items()}
        return self.agent.step(tick, payloads, {source: h.age for source, h in held.items()})

    def finish(self, tick: int) -> bytes:
        """After tick `tick`'s record is out: advance over the tick, then the framed message of
        tick + 1 (for `targets(tick + 1)`)."""
        return frames.pack(tick + 1, self.message(tick + 1))


class Transport(Protocol):
    """The orchestrator's view of a run's agents, wherever they are."""

    def start(self) -> None:
        """Return once every agent is up with its plant loaded; raise RunFault naming who is not."""
        ...

    def release(self, tick: int) -> None:
        """Let every agent compute tick `tick`."""
        ...

    def collect(self, tick: int) -> dict[str, bytes]:
        """Every agent's record of tick `tick`, in vessel order."""
        ...

    def sessions(self) -> dict[str, str]:
        """The session each vessel's messages came from (its Zenoh session id), once started;
        empty where nothing crosses a network."""
        ...


def drive(transport: Transport, ticks: int, on_records: Callable[[int, dict[str, bytes]], None]) -> None:
    """Clock `ticks` ticks (0..ticks-1) and hand every tick's records on."""
    if ticks:
        transport.release(0)
    for tick in range(ticks):
        records = transport.collect(tick)
        if tick + 1 < ticks:
            transport.release(tick + 1)
        on_records(tick, records)
