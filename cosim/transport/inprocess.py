"""The lockstep protocol in one process: the default transport and the reference for Zenoh.

Messages go straight from each agent's cycle into its out-neighbours' inboxes, filed by their
tick as on Zenoh (the tick handed beside the payload instead of framed into its bytes), so both
transports hand agents the same bytes.
"""

from __future__ import annotations

from collections.abc import Sequence

from cosim.transport.links import LinkPlan
from cosim.transport.lockstep import AgentCycle
from cosim.transport.protocol import StepAgent


class InProcessTransport:
    """Agents hosted here, stepped in vessel order."""

    def __init__(self, agents: Sequence[StepAgent], links: LinkPlan | None = None) -> None:
        self.cycles = {agent.vessel_id: AgentCycle(agent, links) for agent in agents}

    def start(self) -> None:
        """Nothing to wait for: the agents' plants were loaded when they were built."""

    def release(self, tick: int) -> None:
        cycles = self.cycles
        for vessel_id, cycle in cycles.items():
            payload = cycle.message(tick)
            for target in cycle.targets(tick):
                cycles[target].inbox.offer(vessel_id, tick, payload)  # `AgentCycle.deliver`, one call less

    def collect(self, tick: int) -> dict[str, bytes]:
        records = {}
        for vessel_id, cycle in self.cycles.items():
            missing = cycle.missing(tick)
            if missing:
                raise LookupError(f"agent {vessel_id}: no message from {', '.join(missing)} for tick {tick}")
            records[vessel_id] = cycle.step(tick)
        return records

    def sessions(self) -> dict[str, str]:
        return {}
