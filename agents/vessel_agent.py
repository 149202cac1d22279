"""A vessel agent: one plant and one control law, stepped tick by tick by the lockstep protocol.

It is sans-IO (it never touches a network): a transport hands it the neighbours' messages of a
tick and carries its message and record away. The same object therefore runs in-process and
inside a Zenoh agent process, which is what makes the two bit-identical.

Between the plant's output buffer and the record's bytes everything is plain floats: with
several agents sharing a core, numpy's per-call overhead on 3-vectors would dominate a tick.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

from agents.control_law import ControlLaw
from cosim.plant import VESSEL_INPUTS, VESSEL_OUTPUTS, Plant
from cosim.records import RecordLayout

PLANT_FIELDS = {name: 1 for name in VESSEL_OUTPUTS} | {"tau": len(VESSEL_INPUTS)}


def received_field(source: str) -> str:
    """Record field holding the message received from `source` (what crossed that edge)."""
    return f"rx.{source}"


def record_fields(law_fields: Mapping[str, int], in_neighbours: Sequence[str], message_size: int) -> dict[str, int]:
    """An agent's full record: plant outputs and inputs, the law's fields, what it received."""
    fields = dict(PLANT_FIELDS) | dict(law_fields)
    return fields | {received_field(source): message_size for source in in_neighbours}


class VesselAgent:
    def __init__(
        self,
        vessel_id: str,
        plant: Plant,
        law: ControlLaw,
        in_neighbours: Sequence[str],
        out_neighbours: Sequence[str],
        step_size: float,
        final_tick: int,
        start_time: float = 0.0,
    ) -> None:
        self.vessel_id = vessel_id
        self.in_neighbours = tuple(in_neighbours)
        self.out_neighbours = tuple(out_neighbours)
        self.plant = plant
        self.law = law
        self.step_size = step_size
        self.final_tick = final_tick
        self.start_time = start_time
        # Record = outputs, tau, the law's record, then each in-neighbour's message (record_fields).
        self.layout = RecordLayout(record_fields(law.record_fields, self.in_neighbours, law.message_size))
        self._message = struct.Struct(f"<{law.message_size}d")
        self._outputs: list[float] = plant.outputs().tolist()
        self._held_inputs: Sequence[float] = (0.0,) * len(VESSEL_INPUTS)

    def time_of(self, tick: int) -> float:
        # Multiplying (not accumulating) keeps every tick's time exact and transport-independent.
        return self.start_time + tick * self.step_size

    def message(self, tick: int) -> bytes:
        return self._message.pack(*self.law.message())

    def step(self, tick: int, inbox: Mapping[str, bytes]) -> bytes:
        t = self.time_of(tick)
        try:
            received = [self._message.unpack(inbox[source]) for source in self.in_neighbours]
        except struct.error:
            raise ValueError(self._bad_message(inbox)) from None
        tau, law_record = self.law.control(t, self._outputs, received)
        self._held_inputs = tau
        flat = [*self._outputs, *tau, *law_record]
        for message in received:
            flat += message
        return self.layout.pack(flat)

    def _bad_message(self, inbox: Mapping[str, bytes]) -> str:
        sizes = ", ".join(f"{source}: {len(inbox[source])}" for source in self.in_neighbours)
        return f"{self.vessel_id}: messages must be {self._message.size} bytes, got ({sizes})"

    def advance(self, tick: int) -> None:
        """Step plant and law over [t_k, t_k+1] with the inputs of tick k held; the last tick is
        only recorded."""
        if tick < self.final_tick:
            self._outputs = self.plant.step(self.time_of(tick), self.step_size, self._held_inputs).tolist()
            self.law.advance(self.step_size)

    def close(self) -> None:
        self.plant.close()
