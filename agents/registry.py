"""Control laws by name: what `controller.type` in a scenario selects.

Each kind says what its agents record and send (so an orchestrator can decode records
without hosting any agent), how to build one vessel's law, and how to evaluate the fleet
as a whole each tick (cooperation errors, composite Lyapunov functions).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from agents.control_law import ControlLaw

if TYPE_CHECKING:
    from cosim.config import Scenario


class FleetEvaluator(Protocol):
    #: fleet field name -> length
    fields: Mapping[str, int]

    def packed(self, where: Sequence[Mapping[str, slice]]) -> Callable[[Sequence[float]], list[float]]:
        """A function from one tick's records, packed into one flat sequence (vessel i's field f
        at `values[where[i][f]]`), to the fleet-wide quantities of that tick, flat in `fields`
        order. The orchestrator's per-tick path, so it builds no dicts."""
        ...


@dataclass(frozen=True)
class LawKind:
    record_fields: Mapping[str, int]
    message_size: int
    build: Callable[[Scenario, int], ControlLaw]
    fleet: Callable[[Scenario], FleetEvaluator]


def law_kind(name: str) -> LawKind:
    from agents import cpf_builder

    kinds = {"cpf": cpf_builder.CPF_KIND}
    try:
        return kinds[name]
    except KeyError:
        raise KeyError(f"unknown controller type {name!r}; known: {', '.join(sorted(kinds))}") from None
