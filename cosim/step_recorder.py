"""The orchestrator's per-tick work, whatever the transport: decode, evaluate, log in a fixed order."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from agents.registry import FleetEvaluator
from agents.vessel_agent import received_field
from cosim.log.writer import RunLogWriter
from cosim.records import RecordLayout


class StepRecorder:
    """Called with every agent's record of a tick (in vessel order); writes that step.

    Records arrive as bytes in the agents' fixed layouts; what each vessel received from each
    in-neighbour is split off into the edge traffic of the log.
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

    def __call__(self, tick: int, records: Mapping[str, bytes]) -> None:
        decoded = {v: self.layouts[v].decode(records[v]) for v in self.vessel_ids}
        edge_messages: list[tuple[str, str, int, float | np.ndarray]] = []
        for target in self.vessel_ids:
            record = decoded[target]
            for source in self.in_neighbours[target]:
                edge_messages.append((source, target, tick, record.pop(received_field(source))))
        fleet_values = self.fleet.evaluate(decoded)
        if self.writer is not None:
            self.writer.write_step(tick, self.time_of(tick), decoded, fleet_values, edge_messages)
        self.ticks_done = tick + 1
        if self.on_step is not None:
            self.on_step(tick)
