"""The pieces of the lockstep protocol that do not depend on a transport: the agent as the
protocol sees it, the inbox that files frames by tick, the events a networked loop waits on,
and the status an agent reports when asked why it is late. The tick order itself is
`cosim.transport.lockstep`.

Agents are sans-IO: they never see the transport, so one agent class runs unchanged in-process
and across machines, with bit-identical results.
"""

from __future__ import annotations

import enum
import json
import queue
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

# A frame with this tick on an agent's record key says: "my subscribers are declared and my
# neighbours and the orchestrator are alive; clock me". Negative, so it is never a real tick.
READY_TICK = -2

# A frame with this tick on an agent's record key says: "I stop for this fault" (the payload,
# UTF-8): an intruder it saw, say, which the orchestrator then names for the whole run.
FAULT_TICK = -3

# The stop reason of a run that went through all its ticks. Any other reason is a fault.
COMPLETED = "completed"


@runtime_checkable
class StepAgent(Protocol):
    """One vessel's controller as the protocol sees it: messages in, messages and a record out."""

    vessel_id: str
    in_neighbours: tuple[str, ...]  # sorted; whose messages it needs each tick
    out_neighbours: tuple[str, ...]  # sorted; who receives its message each tick

    def message(self, tick: int) -> bytes:
        """What it sends on each out-edge at this tick."""
        ...

    def step(self, tick: int, inbox: Mapping[str, bytes], ages: Mapping[str, int] | None = None) -> bytes:
        """Given every in-neighbour's message of this tick: compute, return the record.

        With link models (`ages` given) `inbox` holds only the in-neighbours that have delivered
        anything yet, each's newest message, and `ages` how many ticks ago each was sent. An
        agent of a run without link models is always called without `ages`."""
        ...

    def advance(self, tick: int) -> None:
        """Finish tick `tick` after its record is out (step the plant): off the clock's critical path."""
        ...


class Offer(enum.Enum):
    """What became of a frame offered to a TickInbox."""

    KEPT = "kept"
    STALE = "stale"  # its tick was already handed over
    DUPLICATE = "duplicate"  # this sender already has a frame for that tick: the first one stands
    UNKNOWN_SENDER = "unknown sender"
    TOO_EARLY = "too early"  # further ahead than lockstep allows: a sender out of step
    DROPPED = "dropped"  # the link model drops this message: its sender must not send it


class TickInbox:
    """Frames filed by tick, one per sender, handed over a whole tick at a time.

    Arrival order never matters: a tick is taken only once every sender's frame for it is in,
    and it comes out in sorted sender order. Frames of ticks already taken are stale and
    dropped; a repeated frame never replaces the first; frames of later ticks wait their turn.
    """

    def __init__(self, senders: Iterable[str], *, max_ahead: int = 16) -> None:
        self.senders = tuple(sorted(set(senders)))
        self._known = frozenset(self.senders)
        self._max_ahead = max_ahead
        self._floor = 0  # lowest tick not yet taken
        self._by_tick: dict[int, dict[str, bytes]] = {}

    def offer(self, sender: str, tick: int, payload: bytes) -> Offer:
        if sender not in self._known:
            return Offer.UNKNOWN_SENDER
        if tick < self._floor:
            return Offer.STALE
        if tick > self._floor + self._max_ahead:
            return Offer.TOO_EARLY
        frames = self._by_tick.setdefault(tick, {})
        if sender in frames:
            return Offer.DUPLICATE
        frames[sender] = payload
        return Offer.KEPT

    def missing(self, tick: int) -> tuple[str, ...]:
        frames = self._by_tick.get(tick, {})
        if len(frames) == len(self.senders):  # only known senders are filed: the tick is complete
            return ()
        return tuple(sender for sender in self.senders if sender not in frames)

    def is_complete(self, tick: int) -> bool:
        return not self.missing(tick)

    def take(self, tick: int) -> dict[str, bytes]:
        """Hand over tick `tick` (sorted by sender); it and every older tick become stale."""
        if tick < self._floor:
            raise ValueError(f"tick {tick} was already taken (next is {self._floor})")
        missing = self.missing(tick)
        if missing:
            raise ValueError(f"tick {tick} is incomplete: no frame yet from {', '.join(missing)}")
        by_tick = self._by_tick
        frames = by_tick.pop(tick, {})
        if by_tick:  # frames of other ticks (a sender ahead, or stale): drop those older than this
            for older in [t for t in by_tick if t < tick]:
                del by_tick[older]
        self._floor = tick + 1
        return {sender: frames[sender] for sender in self.senders}


class EventKind(enum.Enum):
    FRAME = "frame"  # a framed message from `source` (a vessel id)
    CLOCK = "clock"  # a framed clock tick or stop
    ALIVE = "alive"  # a liveliness token appeared; `source` is its key
    GONE = "gone"  # a liveliness token disappeared; `source` is its key
    EXITED = "exited"  # a supervised agent process ended; `source` is its vessel, `data` its last words


class Event:
    """One input of a loop (a class, not a NamedTuple: compiled, it is made without a call into
    the interpreter, once per message)."""

    def __init__(self, kind: EventKind, source: str, data: bytes, origin: bytes = b"") -> None:
        self.kind = kind
        self.source = source
        self.data = data
        self.origin = origin  # a frame's sending session id, as its attachment says (b"": none)


class Mailbox:
    """Every input of a loop in one queue, so the loop waits in one place against one deadline.

    Transports post from their own threads; only the loop's thread reads.
    """

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Event] = queue.SimpleQueue()

    def post(self, event: Event) -> None:
        self._queue.put(event)

    def next(self, deadline: float) -> Event | None:
        """The next event, or None once `deadline` (time.monotonic) has passed without one."""
        try:
            return self._queue.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            return None


def name_list(names: Iterable[str]) -> str:
    """`agent v2` or `agents v2, v3`: the culprits of a fault, named in full."""
    names = list(names)
    return ("agent " if len(names) == 1 else "agents ") + ", ".join(names)


class Phase(enum.Enum):
    """Where an agent's loop is within its current tick."""

    START = "start"  # waiting for the liveliness of its neighbours and the orchestrator
    CLOCK = "clock"  # waiting for the clock to release this tick
    MESSAGES = "messages"  # waiting for in-neighbours' messages of this tick
    STEPPING = "stepping"  # inside its own step()


@dataclass(frozen=True)
class AgentStatus:
    """What an agent answers when the orchestrator asks why a record is late."""

    tick: int
    phase: Phase
    missing: tuple[str, ...] = ()  # whom it waits for: in-neighbours' messages, or tokens at start

    def to_bytes(self) -> bytes:
        return json.dumps({"tick": self.tick, "phase": self.phase.value, "missing": self.missing}).encode()

    @classmethod
    def from_bytes(cls, data: bytes) -> AgentStatus:
        fields = json.loads(data)
        return cls(int(fields["tick"]), Phase(fields["phase"]), tuple(fields["missing"]))


def blame_silent(silent: Sequence[str], statuses: Mapping[str, AgentStatus], tick: int) -> tuple[str, ...]:
    """The silent agents at fault, not those only waiting for another silent agent's message.

    An agent that stops or hangs holds up its neighbours, which then send no record either;
    naming them all would hide the one to look at. One that did not answer, or is stuck
    anywhere but waiting for a silent neighbour, is at fault. If every silent agent waits for
    another (a cycle of lost messages), they are all named.
    """
    silent_set = set(silent)

    def only_waiting(vessel: str) -> bool:
        status = statuses.get(vessel)
        return (
            status is not None
            and status.tick == tick
            and status.phase is Phase.MESSAGES
            and bool(status.missing)
            and set(status.missing) <= silent_set
        )

    culprits = tuple(v for v in silent if not only_waiting(v))
    return culprits or tuple(silent)
