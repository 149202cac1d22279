"""Schemas of the project's own channels: flat binary records described by ROS 1 message
definitions (`ros1msg` schemas, `ros1` messages).

Each record is a fixed sequence of 8-byte little-endian numbers (int64 ticks, float64 values,
fixed-length float64 arrays, and nested messages of those, which ROS 1 writes in place with no
length prefix and no padding). A step's records are then cut from the bytes of the float64
values the orchestrator already holds, and a channel's records read back as one numpy array
with a structured dtype, with no per-field Python either way; float64 carries NaN and
infinities as they are. Foxglove decodes ros1 natively, so every
field plots (`/vessels/v1/record.z1[0]`). Why ROS 1 and not ROS 2's CDR, which lays these
records out alike after a 4-byte header: ROS 2's rules reject a capitalised field name, and the
records use the paper's symbols (`V_c`, `V3`). `benchmarks/log_write.py` measures this against
JSON.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

MESSAGE_ENCODING = "ros1"
SCHEMA_ENCODING = "ros1msg"

VESSEL_RECORD_NAME = "cosim/VesselRecord"
FLEET_RECORD_NAME = "cosim/FleetRecord"
EDGES_NAME = "cosim/EdgeMessages"
EDGE_MESSAGE_NAME = "cosim/EdgeMessage"
REALTIME_NAME = "cosim/RealTime"

#: What the extra edge fields of a run with link models say.
EDGE_FIELD_DESCRIPTIONS = {
    "sent": "1 if the source sent its message of this tick, 0 if it sent none (event-triggered sending)",
    "delivered": "1 if the message sent at this tick reaches the receiver by the end of the run, else 0",
    "dropped": "1 if the link model dropped the message sent at this tick, else 0",
    "age": "Age in ticks of the value the receiver used (sent at tick - age); NaN: nothing received yet",
}

NORM_SUFFIX = "_norm"


@dataclass(frozen=True)
class RecordLayout:
    """One channel's record: int64 `counters` (the tick first), then `t`, then float64 `fields`
    (name -> length, arrays for length > 1)."""

    name: str
    description: str
    counters: tuple[str, ...]
    fields: Mapping[str, int]
    descriptions: Mapping[str, str] = field(default_factory=dict)

    @property
    def packer(self) -> struct.Struct:
        """Packs (*counters, t, *values) into one message."""
        return struct.Struct(f"<{len(self.counters)}qd{sum(self.fields.values())}d")

    @property
    def dtype(self) -> np.dtype:
        """One message as a numpy record."""
        parts: list[tuple] = [(name, "<i8") for name in self.counters]
        parts.append(("t", "<f8"))
        return np.dtype(parts + self.values_dtype.descr)

    @property
    def values_dtype(self) -> np.dtype:
        """The `fields` alone as a numpy record."""
        return np.dtype([(name, "<f8") if length == 1 else (name, "<f8", (length,)) for name, length in self.fields.items()])

    def schema(self) -> bytes:
        """The ros1msg definition Foxglove parses (`#` starts a comment)."""
        lines = [f"# {self.description}"]
        lines += [f"int64 {name}  # {self.descriptions.get(name, name)}" for name in self.counters]
        lines.append("float64 t  # Simulation time [s]")
        lines += self.field_lines()
        return ("\n".join(lines) + "\n").encode()

    def field_lines(self) -> list[str]:
        """The `fields` as ros1msg lines."""
        lines = []
        for name, length in self.fields.items():
            kind = "float64" if length == 1 else f"float64[{length}]"
            lines.append(f"{kind} {name}  # {self.descriptions.get(name, name)}")
        return lines


def vessel_record(fields: Mapping[str, int], norms: Sequence[str] = ()) -> RecordLayout:
    """A vessel's logged fields, then the Euclidean norm of each field in `norms`: Foxglove's
    plots have no norm of an array, and |z1| is what one wants to watch."""
    extra = {f"{name}{NORM_SUFFIX}": 1 for name in norms}
    return RecordLayout(
        VESSEL_RECORD_NAME,
        "One vessel's state, inputs, errors and estimates at one step",
        ("tick",),
        {**fields, **extra},
        {"tick": "Lockstep clock tick"} | {f"{name}{NORM_SUFFIX}": f"Euclidean norm of {name}" for name in norms},
    )


def fleet_record(fields: Mapping[str, int]) -> RecordLayout:
    return RecordLayout(
        FLEET_RECORD_NAME, "Fleet-wide cooperation quantities at one step", ("tick",), dict(fields),
        {"tick": "Lockstep clock tick"},
    )


@dataclass(frozen=True)
class EdgesLayout:
    """Every directed edge's message of one step in one record (one message a step, not one an
    edge: each logged message costs the run about a microsecond): `tick`, `tick_sent`, `t`, then
    per edge in `edges` order a nested `cosim/EdgeMessage` of its `value` (the payload) and
    link fields. ROS 1 writes a nested message as its fields in place, so the record is still
    one run of 8-byte numbers, and Foxglove plots each edge by name
    (`/network/edges.from_v1_to_v2.value`)."""

    edges: tuple[tuple[str, str], ...]
    payload_length: int
    extra: Mapping[str, int] = field(default_factory=dict)
    name: ClassVar[str] = EDGES_NAME
    counters: ClassVar[tuple[str, ...]] = ("tick", "tick_sent")

    @property
    def member(self) -> RecordLayout:
        """The nested message of one edge (its counters and `t` are the step's)."""
        return RecordLayout(
            EDGE_MESSAGE_NAME,
            "A message over one directed edge of the communication graph at this step. Without link models: the"
            " message sent and delivered at this tick. With them (sent, delivered, dropped, age): value is what the"
            " receiver used at this tick (NaN: nothing received yet), sent at tick - age",
            (),
            {"value": self.payload_length, **self.extra},
            {"value": "Payload"} | {name: EDGE_FIELD_DESCRIPTIONS.get(name, name) for name in self.extra},
        )

    @property
    def names(self) -> tuple[str, ...]:
        """Each edge's field name, `from_<source>_to_<destination>` (a ROS 1 name: a `-` of an
        id becomes `_`, and a name taken already gets the edge's rank appended)."""
        names: list[str] = []
        for rank, (source, destination) in enumerate(self.edges):
            name = f"from_{source}_to_{destination}".replace("-", "_")
            while name in names:
                name += f"_{rank}"
            names.append(name)
        return tuple(names)

    @property
    def dtype(self) -> np.dtype:
        """One step's record as a numpy record; `edges` holds the per-edge records in edge order."""
        edges = ("edges", self.member.values_dtype, (len(self.edges),))
        return np.dtype([*((name, "<i8") for name in self.counters), ("t", "<f8"), edges])

    def schema(self) -> bytes:
        """The ros1msg definition, the nested type after it as ROS 1 concatenates dependencies."""
        lines = [
            "# The messages over every directed edge of the communication graph at this step",
            "int64 tick  # Lockstep clock tick",
            "int64 tick_sent  # Tick at which the senders published them",
            "float64 t  # Simulation time [s]",
        ]
        lines += [f"{EDGE_MESSAGE_NAME} {name}  # {a} -> {b}" for name, (a, b) in zip(self.names, self.edges)]
        member = self.member
        lines += ["=" * 80, f"MSG: {EDGE_MESSAGE_NAME}", f"# {member.description}", *member.field_lines()]
        return ("\n".join(lines) + "\n").encode()


REALTIME = RecordLayout(
    REALTIME_NAME,
    "Pacing of a run to wall time: what the clock achieved",
    ("tick",),
    {"factor": 1, "factor_mean": 1, "target": 1},
    {
        "tick": "Lockstep clock tick",
        "factor": "Simulated seconds per wall second over the last window",
        "factor_mean": "Simulated seconds per wall second since tick 0",
        "target": "The factor asked for (--realtime)",
    },
)
