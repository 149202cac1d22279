"""A vessel agent: one plant and one control law, stepped tick by tick by the lockstep protocol.

It is sans-IO (it never touches a network): a transport hands it the neighbours' messages of a
tick and carries its message and record away. The same object therefore runs in-process and
inside a Zenoh agent process, which is what makes the two bit-identical.

Multirate: the tick (step h) is the exchange; between two exchanges the agent runs its own loop
`sub_steps` = h / control_step times (read the plant, the law with the neighbours' messages of
the tick held, tau held over control_step, plant and law advanced by control_step), as a
vessel's autopilot runs faster than its radio. The record and the message stay one per tick:
the record is the first sub-step's, at t_k. Every sub-step's start is (tick n + j) control_step,
a product of integers and the control step, never a sum; with one sub-step that is tick h, and
the run is the single-rate one to the bit.

Between the plant's output buffer and the record's bytes everything is plain floats: with
several agents sharing a core, numpy's per-call overhead on 3-vectors would dominate a tick.
"""

from __future__ import annotations

import math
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


def age_field(source: str) -> str:
    """Record field holding the age in ticks of the message from `source` the law used (NaN:
    nothing from it yet); only in runs with link models."""
    return f"age.{source}"


#: Record field, in runs with link models: 1 if the agent sent its message of the tick, 0 if
#: its law sent nothing (event-triggered sending).
SENT_FIELD = "tx.sent"


def record_fields(
    law_fields: Mapping[str, int], in_neighbours: Sequence[str], message_size: int, *, ages: bool = False
) -> dict[str, int]:
    """An agent's full record: plant outputs and inputs, the law's fields, what it received
    (and, with link models, whether it sent its own message and the age of each neighbour's)."""
    fields = dict(PLANT_FIELDS) | dict(law_fields)
    fields |= {received_field(source): message_size for source in in_neighbours}
    if ages:
        fields[SENT_FIELD] = 1
        fields |= {age_field(source): 1 for source in in_neighbours}
    return fields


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
        control_step: float | None = None,
        link_ages: bool = False,
    ) -> None:
        """`control_step` (default: `step_size`) must divide `step_size`: `step_size /
        control_step` is rounded to the number of sub-steps per tick (to 1e-9 relative).
        `link_ages`: the run has link models; `step` is then given the messages' ages, the
        record holds them and whether the agent sent its own message, and the law is told
        them (`ControlLaw.received_ages`)."""
        self.vessel_id = vessel_id
        self.in_neighbours = tuple(in_neighbours)
        self.out_neighbours = tuple(out_neighbours)
        self.plant = plant
        self.law = law
        self.step_size = step_size
        self.final_tick = final_tick
        self.sub_steps, self.control_step = _sub_steps(vessel_id, step_size, control_step)
        self.link_ages = link_ages
        expected = record_fields(law.record_fields, self.in_neighbours, law.message_size, ages=link_ages)
        if layout.fields != expected:
            raise ValueError(f"{vessel_id}: record layout {layout.fields} is not the law's {expected}")
        self.layout = layout
        self._message = struct.Struct(f"<{law.message_size}d")
        self._message_size = law.message_size
        self._outputs: list[float] = plant.outputs().tolist()
        self._held_inputs: Sequence[float] = (0.0,) * len(VESSEL_INPUTS)
        self._received: list[tuple[float, ...]] = []  # the tick's neighbour messages, held over its sub-steps
        self._sent = 1.0  # whether the law sent its message of the current tick

    def time_of(self, tick: int) -> float:
        # Multiplying (not accumulating) keeps every tick's time exact and transport-independent.
        return tick * self.sub_steps * self.control_step

    def message(self, tick: int) -> bytes:
        """The message of `tick`; empty when the law sends nothing at this tick (the lockstep
        still carries the empty frame where a message would go, so receivers know not to
        wait for one)."""
        values = self.law.message(self.time_of(tick))
        if values or not self._message_size:
            self._sent = 1.0
            return self._message.pack(*values)
        if not self.link_ages:
            raise ValueError(f"{self.vessel_id}: a law that skips messages needs a run with link models (their ages)")
        self._sent = 0.0
        return b""

    def step(self, tick: int, inbox: Mapping[str, bytes], ages: Mapping[str, int] | None = None) -> bytes:
        """The record of `tick`. Without link models `inbox` holds every in-neighbour's message
        of the tick. With them (`ages` given) it holds the newest message of each in-neighbour
        heard from so far, `ages` how many ticks old each is; the law gets only those (a
        neighbour not heard from yet is left out) and their ages, and the record holds NaN for
        what was not received."""
        if ages is None and self.link_ages:
            raise ValueError(f"{self.vessel_id}: a run with link models steps agents with the messages' ages")
        t = self.time_of(tick)
        heard = self.in_neighbours if ages is None else [source for source in self.in_neighbours if source in inbox]
        try:
            received = [self._message.unpack(inbox[source]) for source in heard]
        except struct.error:
            raise ValueError(self._bad_message(inbox, heard)) from None
        if ages is not None:
            self.law.received_ages([ages[source] for source in heard])
        tau, law_record = self.law.control(t, self._outputs, received)
        self._held_inputs = tau
        self._received = received
        flat = [*self._outputs, *tau, *law_record]
        if ages is None:
            for message in received:
                flat += message
            return self.layout.pack(flat)
        by_source = dict(zip(heard, received))
        missing = (math.nan,) * self._message_size
        for source in self.in_neighbours:
            flat += by_source.get(source, missing)
        flat.append(self._sent)
        flat += [float(ages[source]) if source in by_source else math.nan for source in self.in_neighbours]
        return self.layout.pack(flat)

    def _bad_message(self, inbox: Mapping[str, bytes], heard: Sequence[str]) -> str:
        sizes = ", ".join(f"{source}: {len(inbox[source])}" for source in heard)
        return f"{self.vessel_id}: messages must be {self._message.size} bytes, got ({sizes})"

    def advance(self, tick: int) -> None:
        """Step plant and law over [t_k, t_k+1]: the first sub-step with the inputs `step` gave,
        each further one with the law evaluated anew at its start from the plant's outputs and
        the tick's neighbour messages, held; the last tick is only recorded."""
        if tick >= self.final_tick:
            return
        plant, law, dt = self.plant, self.law, self.control_step
        first = tick * self.sub_steps
        self._outputs = plant.step(first * dt, dt, self._held_inputs).tolist()
        law.advance(dt)
        for j in range(first + 1, first + self.sub_steps):
            t = j * dt
            tau = law.control(t, self._outputs, self._received)[0]
            self._outputs = plant.step(t, dt, tau).tolist()
            law.advance(dt)

    def close(self) -> None:
        self.plant.close()


def _sub_steps(vessel_id: str, step_size: float, control_step: float | None) -> tuple[int, float]:
    """(sub-steps per tick, the control step): (1, step_size) for one sub-step, so that such a
    run is the single-rate one to the bit."""
    if control_step is None:
        return 1, step_size
    ratio = step_size / control_step if control_step > 0.0 else math.inf
    n = round(ratio) if math.isfinite(ratio) else 0
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(f"{vessel_id}: control step {control_step!r} s does not divide the step {step_size!r} s")
    return n, (step_size if n == 1 else control_step)
