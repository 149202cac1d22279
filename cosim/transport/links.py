"""Seeded link models per directed edge: loss, delay and period, as pure functions of the tick.

Every draw is a counter-based hash of (seed, source, target, tick, stream), never a shared
random stream, so the verdict on a message depends on nothing a transport's timing could change:
the sender (which sends only what its link delivers), the receiver (which waits only for what is
due) and the orchestrator (which logs the drops) evaluate the same model and agree bit for bit.

The Gilbert-Elliott chain is the one stateful piece: its state at tick k follows from its state
at k - 1 and the hash's transition draw of tick k; each holder of an `EdgeLink` evaluates it in
tick order (verdicts are asked for ticks 0, 1, 2, ... and cached), so every holder runs the same
chain.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

from cosim.transport.protocol import Offer

_TRANSITION, _LOSS, _JITTER = 1, 2, 3
_COUNTER = struct.Struct("<QB")
_TOP53 = 2.0**-53


@dataclass(frozen=True)
class Bernoulli:
    p: float  # probability that a message is lost


@dataclass(frozen=True)
class GilbertElliott:
    """Two-state bursty loss; the chain starts in the good state at tick 0."""

    p_good_to_bad: float
    p_bad_to_good: float
    loss_good: float
    loss_bad: float

    @property
    def stationary_bad(self) -> float:
        return self.p_good_to_bad / (self.p_good_to_bad + self.p_bad_to_good)

    @property
    def stationary_loss(self) -> float:
        bad = self.stationary_bad
        return (1.0 - bad) * self.loss_good + bad * self.loss_bad


Loss = Bernoulli | GilbertElliott | None


@dataclass(frozen=True)
class LinkParams:
    """One directed edge's model: `loss`, a delay of `delay_ticks` plus a uniform 0..`jitter_ticks`,
    and a message only every `period` ticks (at ticks 0, period, 2 period, ...)."""

    loss: Loss = None
    delay_ticks: int = 0
    jitter_ticks: int = 0
    period: int = 1

    @property
    def max_delay(self) -> int:
        return self.delay_ticks + self.jitter_ticks


def uniform(key: bytes, tick: int, stream: int) -> float:
    """A uniform draw in [0, 1) for (edge key, tick, stream): 53 bits of a keyed BLAKE2b."""
    digest = hashlib.blake2b(_COUNTER.pack(tick, stream), key=key, digest_size=8).digest()
    return (int.from_bytes(digest, "little") >> 11) * _TOP53


def edge_key(seed: int, source: str, target: str) -> bytes:
    """The hash key of one directed edge of one seed (at most 64 bytes, BLAKE2b's key size)."""
    return hashlib.blake2b(f"cosim-link\0{seed}\0{source}\0{target}".encode(), digest_size=32).digest()


class EdgeLink:
    """One directed edge's verdicts, evaluated in tick order and cached: `delivery(tick)` is the
    tick at which the message sent at `tick` arrives, or None if the link drops it."""

    def __init__(self, params: LinkParams, seed: int, source: str, target: str) -> None:
        self.params = params
        self.source = source
        self.target = target
        self._key = edge_key(seed, source, target)
        self._verdicts: list[int | None] = []
        self._bad = False  # Gilbert-Elliott state before tick 0: good

    def delivery(self, tick: int) -> int | None:
        if tick < 0:
            raise ValueError(f"no message at tick {tick}")
        while len(self._verdicts) <= tick:
            self._verdicts.append(self._evaluate(len(self._verdicts)))
        return self._verdicts[tick]

    def dropped(self, tick: int) -> bool:
        return self.delivery(tick) is None

    def _evaluate(self, tick: int) -> int | None:
        params, key = self.params, self._key
        loss = params.loss
        lost = False
        if isinstance(loss, Bernoulli):
            lost = uniform(key, tick, _LOSS) < loss.p
        elif isinstance(loss, GilbertElliott):
            # The chain moves every tick, whether or not this tick carries a message.
            draw = uniform(key, tick, _TRANSITION)
            self._bad = draw >= loss.p_bad_to_good if self._bad else draw < loss.p_good_to_bad
            lost = uniform(key, tick, _LOSS) < (loss.loss_bad if self._bad else loss.loss_good)
        if lost or tick % params.period:
            return None
        jitter = 0
        if params.jitter_ticks:
            jitter = min(int(uniform(key, tick, _JITTER) * (params.jitter_ticks + 1)), params.jitter_ticks)
        return tick + params.delay_ticks + jitter


@dataclass(frozen=True)
class LinkPlan:
    """The run's link models: one `LinkParams` per directed edge, and the seed of their draws.
    `edge` gives a fresh evaluator each call (its own Gilbert-Elliott chain from tick 0)."""

    seed: int
    params: dict[tuple[str, str], LinkParams]

    def edge(self, source: str, target: str) -> EdgeLink:
        return EdgeLink(self.params[(source, target)], self.seed, source, target)


@dataclass(frozen=True)
class Held:
    """What a receiver holds from one in-neighbour at a tick: the newest delivered message (by
    the tick it was sent) and its age in ticks."""

    payload: bytes
    age: int


class LinkedInbox:
    """A receiver's inbox behind link models: frames filed by the tick they were sent, handed
    over as each in-neighbour's newest delivered message.

    Tick k waits only for the frames the models deliver at k (sent at s <= k with delivery
    tick k); a lost message is never sent and never waited for, one in flight is kept until it
    is due. Tick k then holds, per sender, the newest message (highest sending tick) of those
    delivered at or before k, with age k - s; a sender with nothing delivered yet is left out.
    Ticks are taken in order 0, 1, 2, ...

    An empty payload says "nothing sent at this tick" (event-triggered sending): the lockstep
    carries it where the message would have gone, so the receiver knows not to wait, and it
    never replaces what the receiver holds.
    """

    def __init__(self, links: dict[str, EdgeLink], *, max_ahead: int = 16) -> None:
        self.senders = tuple(sorted(links))
        self._links = links
        self._max_ahead = max_ahead
        self._floor = 0  # lowest tick not yet taken
        self._evaluated = 0  # sending ticks whose verdicts are filed in _due
        self._due: dict[int, list[tuple[str, int]]] = {}  # delivery tick -> (sender, sending tick)
        self._pending: dict[tuple[str, int], bytes] = {}
        self._held: dict[str, tuple[int, bytes]] = {}

    def _evaluate_to(self, tick: int) -> None:
        while self._evaluated <= tick:
            s = self._evaluated
            for sender in self.senders:
                delivery = self._links[sender].delivery(s)
                if delivery is not None:
                    self._due.setdefault(delivery, []).append((sender, s))
            self._evaluated += 1

    def offer(self, sender: str, tick: int, payload: bytes) -> Offer:
        if sender not in self._links:
            return Offer.UNKNOWN_SENDER
        if tick < 0:
            return Offer.STALE
        if tick > self._floor + self._max_ahead:
            return Offer.TOO_EARLY
        self._evaluate_to(tick)
        delivery = self._links[sender].delivery(tick)
        if delivery is None:
            return Offer.DROPPED
        if delivery < self._floor:
            return Offer.STALE  # waited for and taken already: this is a second copy
        if (sender, tick) in self._pending:
            return Offer.DUPLICATE
        self._pending[(sender, tick)] = payload
        return Offer.KEPT

    def missing(self, tick: int) -> tuple[str, ...]:
        self._evaluate_to(tick)
        absent = {sender for sender, sent in self._due.get(tick, ()) if (sender, sent) not in self._pending}
        return tuple(sender for sender in self.senders if sender in absent)

    def take(self, tick: int) -> dict[str, Held]:
        if tick != self._floor:
            raise ValueError(f"tick {tick} out of order (next is {self._floor})")
        missing = self.missing(tick)
        if missing:
            raise ValueError(f"tick {tick} is incomplete: no frame yet from {', '.join(missing)}")
        for sender, sent in self._due.pop(tick, ()):
            payload = self._pending.pop((sender, sent))
            if payload and (sender not in self._held or sent > self._held[sender][0]):
                self._held[sender] = (sent, payload)
        self._floor = tick + 1
        return {
            sender: Held(self._held[sender][1], tick - self._held[sender][0])
            for sender in self.senders
            if sender in self._held
        }
