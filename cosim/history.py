"""What a run keeps in memory while it goes, so that its metrics and figures never read the log back.

The orchestrator already holds every tick's records as one flat buffer of float64; the history
copies the numbers its controller type's metrics, summary and figures read (`history_fields`)
into rows preallocated for the whole run, one numpy gather a tick, and the fleet's values and, in
a run with link models, each edge's link fields beside them. At the end it hands them out as a
`RunLog`, the reader's own type, so metrics and figures take the same arrays from a run in
memory as from its file: the same numbers to the bit (the log keeps every finite float64
exactly and reads a non-finite one back as NaN; the history turns one into NaN too). The edges'
payloads are not kept.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cosim.log.reader import RunLog
from cosim.plan import RunPlan


class RunHistory:
    """Rows for every tick of `plan`: each vessel's kept fields, the fleet's values, and per
    edge its `edge_fields` (those a run with link models logs after each payload).
    `where[vessel][field]` is the field's slice in a tick's flat values."""

    def __init__(self, plan: RunPlan, where: Mapping[str, Mapping[str, slice]], edge_fields: Mapping[str, int]) -> None:
        self.plan = plan
        kept = [name for name in plan.controller.history_fields if name in plan.logged_fields]
        self._fields = {name: plan.logged_fields[name] for name in kept}
        positions: list[int] = []
        for vessel_id in plan.ids:
            for name in kept:
                positions += range(where[vessel_id][name].start, where[vessel_id][name].stop)
        self._positions = np.array(positions, dtype=np.intp)
        self._edge_fields = dict(edge_fields)
        extra = sum(self._edge_fields.values())
        stride = plan.message_size + extra
        self._edge_extras = np.array(
            [rank * stride + plan.message_size + k for rank in range(len(plan.edges)) for k in range(extra)], dtype=np.intp
        )
        ticks = plan.ticks
        self._rows = np.empty((ticks, len(positions)))
        self._fleet = np.empty((ticks, sum(plan.fleet.fields.values())))
        self._edges = np.empty((ticks, len(self._edge_extras)))
        self.ticks = 0

    def keep(self, tick: int, flat: np.ndarray, fleet: Sequence[float], edges: np.ndarray) -> None:
        """Tick `tick`'s numbers: `flat` every record's values in vessel order, `fleet` the fleet's
        values, `edges` what the log gets for the edges (per edge its payload, then its fields)."""
        self._rows[tick] = flat[self._positions]  # faster than np.take(out=) on a row
        self._fleet[tick] = fleet
        if len(self._edge_extras):
            self._edges[tick] = edges[self._edge_extras]
        self.ticks = tick + 1

    def run_log(self, path: Path, run: dict[str, str], scenario_yaml: str, paths: Mapping[str, np.ndarray]) -> RunLog:
        """The kept ticks as a `RunLog` of views into the history's rows (no copy); `path`,
        `run`, `scenario_yaml` and `paths` as the log holds them."""
        plan, count = self.plan, self.ticks
        for block in (self._rows, self._fleet):
            block[np.isinf(block)] = np.nan
        rows, fleet_rows = self._rows[:count], self._fleet[:count]
        ticks = np.arange(count, dtype=np.int64)
        t = np.array([plan.time_of(tick) for tick in ticks.tolist()])
        vessels, start = {}, 0
        for vessel_id in plan.ids:
            vessels[vessel_id] = {}
            for name, length in self._fields.items():
                vessels[vessel_id][name] = rows[:, start] if length == 1 else rows[:, start : start + length]
                start += length
        fleet, place = {}, 0
        for name, length in plan.fleet.fields.items():
            fleet[name] = fleet_rows[:, place] if length == 1 else fleet_rows[:, place : place + length]
            place += length
        edges, column = {}, 0
        for edge in plan.edges:
            edges[edge] = {"tick": ticks, "t": t, "tick_sent": ticks}
            for name in self._edge_fields:
                edges[edge][name] = self._edges[:count, column]
                column += 1
        return RunLog(
            path=path, run=run, scenario_yaml=scenario_yaml, ticks=ticks, t=t, vessels=vessels, fleet=fleet,
            edges=edges, paths=dict(paths), complete=True,
        )
