"""The step protocol in one process: the default transport and the reference for Zenoh.

Messages travel through a bus keyed exactly like the Zenoh key space (one key per directed
edge) and framed with their tick, so both transports hand agents the same bytes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from cosim.transport import frames
from cosim.transport.keys import RunKeys
from cosim.transport.protocol import StepAgent


class InProcessBus:
    """Edge key -> frames by tick. Taking a frame removes it, so nothing is read twice."""

    def __init__(self) -> None:
        self._frames: dict[str, dict[int, bytes]] = {}

    def put(self, key: str, frame: bytes) -> None:
        tick, _ = frames.unpack(frame)
        self._frames.setdefault(key, {}).setdefault(tick, frame)

    def take(self, key: str, tick: int) -> bytes:
        try:
            frame = self._frames[key].pop(tick)
        except KeyError:
            raise LookupError(f"no message on {key} for tick {tick}") from None
        return frames.unpack(frame)[1]


def run_inprocess(
    agents: Sequence[StepAgent],
    keys: RunKeys,
    ticks: int,
    on_records: Callable[[int, dict[str, bytes]], None],
) -> None:
    """Drive `ticks` lockstep ticks; each agent sees the calls in the protocol's order."""
    bus = InProcessBus()

    def publish(tick: int) -> None:
        for agent in agents:
            frame = frames.pack(tick, agent.message(tick))
            for target in agent.out_neighbours:
                bus.put(keys.edge(agent.vessel_id, target), frame)

    publish(0)
    for tick in range(ticks):
        records = {}
        for agent in agents:
            inbox = {source: bus.take(keys.edge(source, agent.vessel_id), tick) for source in agent.in_neighbours}
            records[agent.vessel_id] = agent.step(tick, inbox)
        for agent in agents:
            agent.advance(tick)
        if tick + 1 < ticks:
            publish(tick + 1)
        on_records(tick, records)
