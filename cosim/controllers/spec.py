"""What every controller type offers the framework: its settings model, its fleet evaluator,
its summary table."""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from pydantic import ValidationError

from cosim.config.fields import StrictModel, located
from cosim.config.merge import deep_merge
from cosim.config.messages import first_problem, show

if TYPE_CHECKING:
    from cosim.config.scenario import Scenario


class ControllerSpec(StrictModel):
    """A controller type's settings; its `type` field's default names the type."""

    type: str

    #: top-level keys that hold for the whole fleet, so a vessel may not state its own value
    #: (key -> why, for the message)
    FLEET_WIDE: ClassVar[Mapping[str, str]] = {}

    def for_vessel(self, override: Mapping[str, Any]) -> ControllerSpec:
        """This (the fleet's) section with one vessel's own `controller:` mapping laid over it
        by the scenarios' merge rule, validated by the same type's model. Problems raise
        `located(message, at)`, `at` a key path inside `override`."""
        kind = override.get("type", self.type)
        if kind != self.type:
            raise located(
                f"expected {self.type!r} (a vessel's controller is of the fleet's controller type), got {show(kind)}",
                ("type",),
            )
        for key, why in self.FLEET_WIDE.items():
            if key in override:
                raise located(f"{why}: set controller.{key} instead", (key,))
        self.check_vessel_override(override)
        try:
            return type(self).model_validate(deep_merge(self.model_dump(), override))
        except ValidationError as error:
            at, message = first_problem(error)
            raise located(message, at) from None

    def check_vessel_override(self, override: Mapping[str, Any]) -> None:
        """Raise `located(message, at)` for what a vessel's own mapping may not say although
        the fleet's section may (e.g. a list of one value per vessel)."""

    @abstractmethod
    def check_fleet(self, scenario: Scenario) -> None:
        """Raise `located(message, at)` (at: a key path from the scenario's root) when the
        fleet or graph cannot work with this controller."""

    @abstractmethod
    def vessel_settings(self, scenario: Scenario, index: int, plant_parameters: Mapping[str, float] | None) -> Any:
        """Vessel `index`'s controller settings as plain values (a dataclass of the controller
        library), called on that vessel's own section (`scenario.controller_of(index)`).
        `plant_parameters` are the true parameter values of its plant, where known."""


class FleetEvaluator(Protocol):
    #: fleet field name -> length
    fields: Mapping[str, int]

    def packed(self, where: Sequence[Mapping[str, slice]]) -> Callable[[memoryview], list[float]]:
        """A function from one tick's records, packed into one flat memoryview of float64 (vessel
        i's field f at `values[where[i][f]]`; index it, or read it as a buffer in C), to the
        fleet-wide quantities of that tick, flat in `fields` order. The orchestrator's per-tick
        path, so it builds no dicts."""
        ...


@dataclass(frozen=True)
class SummaryTable:
    """What `cosim run` and `cosim summarize` print: one row per vessel, then fleet lines."""

    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...]
