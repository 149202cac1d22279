"""One entry per controller type: what `controller.type` in a scenario selects.

An entry says how to read the type's settings, how to build one vessel's law from them, what
its agents record and send (so an orchestrator can decode records without hosting any agent),
how to evaluate the fleet each tick, and how to summarise and draw a run. A new controller
plugs in by writing its law under `agents/` and one entry here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import SerializeAsAny, WrapValidator

from agents.control_law import ControlLaw
from agents.cpf.controller import CPF_RECORD_FIELDS, build_cpf_controller, cpf_message_size
from agents.graph import Edge
from agents.los.law import LOS_RECORD_FIELDS, build_los
from agents.paths import DesiredPath
from cosim.config.fields import model_for_type
from cosim.controllers import cpf, los
from cosim.controllers.spec import ControllerSpec, FleetEvaluator, SummaryTable

if TYPE_CHECKING:
    from cosim.log.reader import RunLog


@dataclass(frozen=True)
class ControllerType:
    spec: type[ControllerSpec]
    #: vessel settings (what `spec.vessel_settings` gave) and path -> that vessel's law
    build: Callable[[Any, DesiredPath], ControlLaw]
    record_fields: Mapping[str, int]
    #: vessel settings -> floats per message (the same for every vessel of a run: `RunPlan.message_size`)
    message_size: Callable[[Any], int]
    #: every vessel's settings and the graph's edges (vessel indices) -> the fleet evaluator
    fleet: Callable[[Sequence[Any], Sequence[Edge]], FleetEvaluator]
    #: a run's log and its vessels' settings (None when read back from a log alone) -> metrics
    metrics: Callable[[RunLog, Sequence[Any] | None], dict[str, float]]
    #: fleet-wide metric -> axis label, for the plots that compare the cases of a batch
    batch_metrics: Mapping[str, str]
    summary: Callable[[RunLog, Mapping[str, float]], SummaryTable]
    #: the run's figures, each a function of a run's log and a file stem that draws one beside
    #: the stem and returns its path (one at a time: `cosim run` draws them side by side)
    figures: tuple[Callable[[RunLog, Path], Path], ...]
    #: the vessel fields `metrics`, `summary` and `figures` read: all a run keeps of its
    #: vessels' records in memory (`cosim.history`)
    history_fields: tuple[str, ...]
    #: a vessel's settings -> how far along its path it may travel per second (for drawing)
    path_speed: Callable[[Any], float]
    #: a vessel's settings -> whether its law may send nothing at a tick (event-triggered
    #: sending): the run then needs link models, ideal ones if the scenario has none, for the ages
    skips_messages: Callable[[Any], bool] = lambda settings: False

    @property
    def name(self) -> str:
        return self.spec.model_fields["type"].default


CPF = ControllerType(
    spec=cpf.CpfSpec, build=build_cpf_controller, record_fields=CPF_RECORD_FIELDS,
    message_size=cpf_message_size, fleet=cpf.fleet, metrics=cpf.metrics, batch_metrics=cpf.BATCH_METRICS,
    summary=cpf.summary, figures=cpf.FIGURES, history_fields=cpf.HISTORY_FIELDS, path_speed=cpf.path_speed,
    skips_messages=cpf.skips_messages,
)
LOS = ControllerType(
    spec=los.LosSpec, build=build_los, record_fields=LOS_RECORD_FIELDS,
    message_size=los.message_size, fleet=los.fleet, metrics=los.metrics, batch_metrics=los.BATCH_METRICS,
    summary=los.summary, figures=los.FIGURES, history_fields=los.HISTORY_FIELDS, path_speed=los.path_speed,
)
CONTROLLER_TYPES: dict[str, ControllerType] = {entry.name: entry for entry in (CPF, LOS)}
DEFAULT_CONTROLLER = CPF.name


def controller_type(name: str) -> ControllerType:
    try:
        return CONTROLLER_TYPES[name]
    except KeyError:
        raise KeyError(f"unknown controller type {name!r}; known: {', '.join(CONTROLLER_TYPES)}") from None


def _choose_controller_model(value: Any, handler: Any) -> ControllerSpec:
    if isinstance(value, ControllerSpec):
        return value
    entry = model_for_type(value, CONTROLLER_TYPES, "a mapping of controller settings", default=DEFAULT_CONTROLLER)
    return entry.spec.model_validate(value)


ControllerField = Annotated[SerializeAsAny[ControllerSpec], WrapValidator(_choose_controller_model)]


def default_controller() -> ControllerSpec:
    return CONTROLLER_TYPES[DEFAULT_CONTROLLER].spec()
