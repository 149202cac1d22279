"""The orchestrator's per-tick work, whatever the transport: decode, evaluate, log in a fixed
order, and keep what the run's metrics and figures need."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from agents.vessel_agent import SENT_FIELD, age_field, received_field
from cosim.history import RunHistory
from cosim.log.writer import RunLogWriter
from cosim.plan import RunPlan

#: The edge fields of a run with link models, after each edge's payload (`StepRecorder._with_drops`).
LINK_EDGE_FIELDS = {"sent": 1, "delivered": 1, "dropped": 1, "age": 1}


class StepRecorder:
    """Called with every agent's record of a tick (in vessel order); writes that step.

    Records arrive as bytes in the plan's layouts; what each vessel received from each
    in-neighbour is split off into the edge traffic of the log. Every tick is on the critical
    path of a co-simulated run, so a tick's records are joined once into one flat buffer: the
    fleet evaluator reads its few numbers from it in place, the writer and the history take
    theirs by one numpy gather each at precomputed positions, never a float apiece.

    With link models each edge's message also says whether its source sent the message of the
    tick (from the sender's record), whether that message reaches the receiver by the end of
    the run or the link dropped it (the recorder evaluates the same seeded models the agents
    do; a message not sent is neither), and the age of the value the receiver used (from the
    receiver's record).
    """

    def __init__(self, plan: RunPlan, writer: RunLogWriter, on_step: Callable[[int], None] | None = None) -> None:
        self.plan = plan
        self.writer = writer
        self.on_step = on_step
        self.ticks_done = 0
        self._sizes = [v.layout.byte_size for v in plan.vessels]
        where: dict[str, dict[str, slice]] = {}
        start = 0
        for vessel in plan.vessels:
            where[vessel.id] = {
                name: slice(start + place.start, start + place.stop) for name, place in vessel.layout.slices.items()
            }
            start += vessel.layout.size
        self._evaluate_fleet = plan.fleet.packed([where[v] for v in plan.ids])
        self._ids = plan.ids  # a property that builds its tuple: taken once
        self.history = RunHistory(plan, where, LINK_EDGE_FIELDS if plan.links is not None and plan.edges else {})
        # Where each number the writer takes lies in a tick's flat values: every vessel's logged
        # fields, then every edge's payload as its target received it.
        positions: list[int] = []
        for vessel_id in plan.ids:
            for name in plan.logged_fields:
                positions += range(where[vessel_id][name].start, where[vessel_id][name].stop)
        self._vessel_length = len(positions)
        for source, target in plan.edges:
            place = where[target][received_field(source)]
            positions += range(place.start, place.stop)
            if plan.links is not None:
                positions += (where[source][SENT_FIELD].start, where[target][age_field(source)].start)
        self._positions = np.array(positions, dtype=np.intp)
        self._links = None if plan.links is None else [plan.links.edge(a, b) for a, b in plan.edges]
        self._payload = plan.message_size
        self._final_tick = plan.scenario.steps

    def __call__(self, tick: int, records: Mapping[str, bytes]) -> None:
        blobs = [records[v] for v in self._ids]
        if list(map(len, blobs)) != self._sizes:
            for vessel, blob in zip(self.plan.vessels, blobs):
                if len(blob) != vessel.layout.byte_size:
                    raise ValueError(f"vessel {vessel.id}: record of {len(blob)} bytes at tick {tick}, "
                                     f"its layout has {vessel.layout.byte_size}")
        flat = b"".join(blobs)
        array = np.frombuffer(flat, dtype="<f8")  # the records' layout: little-endian float64
        arranged = array[self._positions]
        split = self._vessel_length
        edges = arranged[split:]
        if self._links is not None:
            edges = self._with_drops(tick, edges)
        fleet = self._evaluate_fleet(array.data)  # read in place: Python floats, no copy of the tick
        self.writer.write_packed_step(tick, self.plan.time_of(tick), arranged[:split], fleet, edges)
        self.history.keep(tick, array, fleet, edges)
        self.ticks_done = tick + 1
        if self.on_step is not None:
            self.on_step(tick)

    def _with_drops(self, tick: int, edges: np.ndarray) -> np.ndarray:
        """Per edge (payload..., sent, age) to (payload..., sent, delivered, dropped, age)."""
        size = self._payload
        given = edges.reshape(-1, size + 2)
        flags: list[tuple[float, float, float]] = []
        for link, sent in zip(self._links or (), given[:, size].tolist()):
            if not sent:
                flags.append((0.0, 0.0, 0.0))  # nothing sent: nothing to lose
            else:
                arrival = link.delivery(tick)
                flags.append((1.0, 0.0, 1.0) if arrival is None else (1.0, float(arrival <= self._final_tick), 0.0))
        out = np.empty((len(given), size + 4))
        out[:, :size] = given[:, :size]
        out[:, size : size + 3] = np.reshape(flags, (len(given), 3))  # also for a run without edges
        out[:, size + 3] = given[:, size + 1]
        return out.ravel()
