"""What a vessel controller must offer to be hosted by a vessel agent.

The agent knows nothing of the law's mathematics: it hands over the plant's canonical outputs
and the neighbours' messages, applies the returned inputs, and logs the returned record. A new
controller plugs in beside the paper's by implementing this protocol and registering a builder
in `agents.registry`.

Everything crossing this interface is plain floats (no arrays): it runs for every vessel at
every tick, and the agent packs the record straight into its bytes.

Per tick the agent calls `control` then `advance` once per control sub-step (h / control_step of
them, one by default), with the same neighbour messages each time (those of the tick, held), and
`message` once after the last `advance` (and once before the first tick). Only the first
`control` of a tick is logged; the law must take `h` from `advance` and never assume the
tick's step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol


class ControlLaw(Protocol):
    #: record field name -> length (1 for a scalar); fixed for the whole run.
    record_fields: Mapping[str, int]
    #: length of the float64 vector sent to every out-neighbour each tick.
    message_size: int

    def message(self, t: float) -> Sequence[float]:
        """What the neighbours need from this vessel at the tick of time t (`message_size`
        floats), or nothing (an empty sequence): no message this tick, the neighbours keep what
        they have (event-triggered sending; only in runs with link models, which tell the
        receivers the age of what they hold)."""
        ...

    def control(
        self, t: float, outputs: Sequence[float], neighbour_messages: Sequence[Sequence[float]]
    ) -> tuple[Sequence[float], Sequence[float]]:
        """Inputs (tau_u, tau_v, tau_r) to hold from t on, and the law's record of tick t: its
        `record_fields` flattened in their order, each vector's components in a row."""
        ...

    def received_ages(self, ages: Sequence[int]) -> None:
        """Only in runs with link models, before each tick's first `control`: how many ticks
        old each of the neighbour messages `control` is given is (same order). The messages
        are then only those of neighbours heard from so far, each the newest delivered. A law
        without messages may ignore it."""
        ...

    def advance(self, h: float) -> None:
        """Integrate the law's own states over [t, t+h] from what `control` saw at t (h the
        control step, which may be a fraction of the exchange step)."""
        ...
