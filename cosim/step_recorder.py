"""The orchestrator's per-tick work, whatever the transport: decode, evaluate, log in a fixed order."""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable, Mapping, Sequence

from agents.registry import FleetEvaluator
from agents.vessel_agent import received_field
from cosim.log.writer import RunLogWriter
from cosim.records import RecordLayout


class StepRecorder:
    """Called with every agent's record of a tick (in vessel order); writes that step.

    Records arrive as bytes in the agents' fixed layouts; what each vessel received from each
    in-neighbour is split off into the edge traffic of the log. Every tick is on the critical
    path of a co-simulated run, so a tick's records are unpacked once into one flat tuple, and
    the fleet evaluator and the writer take their numbers from it by precomputed positions.
    """

    def __init__(
        self,
        vessel_ids: Sequence[str],
        layouts: Mapping[str, RecordLayout],
        in_neighbours: Mapping[str, Sequence[str]],
        fleet: FleetEvaluator,
        writer: RunLogWriter | None,
        time_of: Callable[[int], float],
        on_step: Callable[[int], None] | None = None,
    ) -> None:
        self.vessel_ids = tuple(vessel_ids)
        self.layouts = layouts
        self.in_neighbours = {v: tuple(in_neighbours[v]) for v in self.vessel_ids}
        self.fleet = fleet
        self.writer = writer
        self.time_of = time_of
        self.on_step = on_step
        self.ticks_done = 0

        self._sizes = [8 * layouts[v].size for v in self.vessel_ids]
        self._unpack = struct.Struct(f"<{sum(self._sizes) // 8}d").unpack
        self._where: dict[str, dict[str, slice]] = {}
        start = 0
        for vessel_id in self.vessel_ids:
            layout = layouts[vessel_id]
            self._where[vessel_id] = {
                name: slice(start + place.start, start + place.stop) for name, place in layout.slices.items()
            }
            start += layout.size
        if writer is not None:
            self._evaluate_fleet = fleet.packed([self._where[v] for v in self.vessel_ids])
            self._vessel_length, self._arrange = self._plan_log(writer)

    def _plan_log(self, writer: RunLogWriter) -> tuple[int, Callable[[tuple[float, ...]], tuple[float, ...]]]:
        """Where, in a tick's flat values, each number the writer takes lies: every vessel's
        logged fields, then every edge's payload. Layouts that do not fit the log fail here."""
        if set(writer.vessel_ids) != set(self.vessel_ids):
            raise ValueError(f"the log is for vessels {list(writer.vessel_ids)}, the records for {list(self.vessel_ids)}")
        if list(self.fleet.fields.items()) != list(writer.fleet_fields.items()):
            raise ValueError(f"the fleet evaluator gives {self.fleet.fields}, the log expects {writer.fleet_fields}")
        logged = writer.vessel_fields
        positions: list[int] = []
        for vessel_id in writer.vessel_ids:
            expected = logged | {received_field(s): writer.edge_payload_length for s in self.in_neighbours[vessel_id]}
            if self.layouts[vessel_id].fields != expected:
                raise ValueError(
                    f"vessel {vessel_id!r}: record fields {self.layouts[vessel_id].fields} do not match"
                    f" the logged fields and what it receives, {expected}"
                )
            where = self._where[vessel_id]
            for name in logged:
                positions += range(where[name].start, where[name].stop)
        vessel_length = len(positions)
        received = {(source, target) for target in self.vessel_ids for source in self.in_neighbours[target]}
        if received != set(writer.edges):
            raise ValueError(f"the vessels receive over {sorted(received)}, the log's edges are {sorted(writer.edges)}")
        for source, target in writer.edges:
            place = self._where[target][received_field(source)]
            positions += range(place.start, place.stop)
        return vessel_length, operator.itemgetter(*positions)

    def __call__(self, tick: int, records: Mapping[str, bytes]) -> None:
        blobs = [records[v] for v in self.vessel_ids]
        if list(map(len, blobs)) != self._sizes:
            for vessel_id, blob in zip(self.vessel_ids, blobs):
                self.layouts[vessel_id].decode(blob)  # raises, naming the sizes
        values = self._unpack(b"".join(blobs))
        if self.writer is not None:
            arranged = self._arrange(values)
            split = self._vessel_length
            self.writer.write_packed_step(
                tick, self.time_of(tick), arranged[:split], self._evaluate_fleet(values), arranged[split:]
            )
        self.ticks_done = tick + 1
        if self.on_step is not None:
            self.on_step(tick)
