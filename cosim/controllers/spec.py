"""What every controller type offers the framework: its settings model, its fleet evaluator,
its summary table."""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from cosim.config.fields import StrictModel

if TYPE_CHECKING:
    from cosim.config.scenario import Scenario


class ControllerSpec(StrictModel):
    """A controller type's settings; its `type` field's default names the type."""

    type: str

    @abstractmethod
    def check_fleet(self, scenario: Scenario) -> None:
        """Raise `located(message, at)` (at: a key path from the scenario's root) when the
        fleet or graph cannot work with this controller."""

    @abstractmethod
    def vessel_settings(self, scenario: Scenario, index: int, plant_parameters: Mapping[str, float] | None) -> Any:
        """Vessel `index`'s controller settings as plain values (a dataclass of the controller
        library). `plant_parameters` are the true parameter values of its plant, where known."""


class FleetEvaluator(Protocol):
    #: fleet field name -> length
    fields: Mapping[str, int]

    def packed(self, where: Sequence[Mapping[str, slice]]) -> Callable[[Sequence[float]], list[float]]:
        """A function from one tick's records, packed into one flat sequence (vessel i's field f
        at `values[where[i][f]]`), to the fleet-wide quantities of that tick, flat in `fields`
        order. The orchestrator's per-tick path, so it builds no dicts."""
        ...


@dataclass(frozen=True)
class SummaryTable:
    """What `cosim run` and `cosim summarize` print: one row per vessel, then fleet lines."""

    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...]
