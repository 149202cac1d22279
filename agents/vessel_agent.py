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
from typing import Protocol

from agents.control_law import ControlLaw
from agents.records import RecordLayout

# The canonical vessel signals every plant offers and every control law sees, in this order:
# forces and moment in the body frame (N, N, N m); inertial pose (m, m, rad, psi counter-
# clockwise from x) and body-frame velocity relative to the water (m/s, m/s, rad/s).
VESSEL_INPUTS: tuple[str, ...] = ("tau_u", "tau_v", "tau_r")
VESSEL_OUTPUTS: tuple[str, ...] = ("x", "y", "psi", "u_r", "v_r", "r")

PLANT_FIELDS = dict.fromkeys(VESSEL_OUTPUTS, 1) | {"tau": len(VESSEL_INPUTS)}


class FloatVector(Protocol):
    """A float buffer (a numpy array, say) read out as plain floats once per tick."""

    def tolist(self) -> list[float]: ...


class VesselPlant(Protocol):
    """What the agent needs of its plant: the canonical outputs, a macro step, and release."""

    def outputs(self) -> FloatVector: ...

    def step(self, t: float, h: float, inputs: Sequence[float]) -> FloatVector: ...

    def close(self) -> None: ...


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
        plant: VesselPlant,
        law: ControlLaw,
        in_neighbours: Sequence[str],
        out_neighbours: Sequence[str],
        layout: RecordLayout,
        step_size: float,
        final_tick: int,
    ) -> None:
        self.vessel_id = vessel_id
        self.in_neighbours = tuple(in_neighbours)
        self.out_neighbours = tuple(out_neighbours)
        self.plant = plant
        self.law = law
        self.step_size = step_size
        self.final_tick = final_tick
        expected = record_fields(law.record_fields, self.in_neighbours, law.message_size)
        if layout.fields != expected:
            raise ValueError(f"{vessel_id}: record layout {layout.fields} is not the law's {expected}")
        self.layout = layout
        self._message = struct.Struct(f"<{law.message_size}d")
        self._outputs: list[float] = plant.outputs().tolist()
        self._held_inputs: Sequence[float] = (0.0,) * len(VESSEL_INPUTS)

    def time_of(self, tick: int) -> float:
        # Multiplying (not accumulating) keeps every tick's time exact and transport-independent.
        return tick * self.step_size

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
