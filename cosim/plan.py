"""The run plan: a scenario resolved once into everything a run needs, as plain values.

Vessels with their plants and paths, neighbours, controller settings, record layouts, directed
edges and the fleet evaluator are computed here and nowhere else; the agents, the recorder and
the log writer are all handed the same plan, in this process or (rebuilt from the same
scenario) in an agent process on another machine.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from agents.paths import DesiredPath
from agents.records import RecordLayout
from agents.vessel_agent import record_fields
from cosim.config.links import LinksSpec
from cosim.config.paths import build_path
from cosim.config.resolved import ResolvedFmu, resolve_fmu
from cosim.config.scenario import Scenario
from cosim.controllers.registry import ControllerType, controller_type
from cosim.controllers.spec import FleetEvaluator
from cosim.fmu.build import BUILTIN_MODELS, load_spec
from cosim.fmu.builtin import builtin_fmu
from cosim.plant.description import describe
from cosim.transport.links import LinkPlan


@dataclass(frozen=True, eq=False)
class VesselPlan:
    index: int  # position in the scenario's `vessels`, the numbering of its edges
    id: str
    fmu: ResolvedFmu
    initial: tuple[float, ...]  # canonical outputs at t = 0 (x, y, psi, u_r, v_r, r)
    path: DesiredPath
    neighbours: tuple[str, ...]  # whom it hears and tells each tick, in vessel order
    controller: Any  # the controller type's settings of this vessel (plain values)
    layout: RecordLayout


@dataclass(frozen=True, eq=False)
class RunPlan:
    scenario: Scenario
    controller: ControllerType
    vessels: tuple[VesselPlan, ...]
    edges: tuple[tuple[str, str], ...]  # directed (source, target), both ways of each graph edge
    fleet: FleetEvaluator
    logged_fields: Mapping[str, int]  # a vessel's record less what it received (logged per edge)
    links: LinkPlan | None = None  # the link models of the scenario's `links:` section (ideal ones for event sending)
    message_size: int = 1  # floats per message, every vessel's (the controller's for its settings)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(v.id for v in self.vessels)

    @property
    def step(self) -> float:
        return self.scenario.time.step

    @property
    def control_step(self) -> float:
        """Each agent's own control and plant step between exchanges: divides `step`."""
        return self.scenario.time.control_period

    @property
    def ticks(self) -> int:
        """Ticks 0..steps: the last one is only recorded."""
        return self.scenario.steps + 1

    @cached_property
    def by_id(self) -> dict[str, VesselPlan]:
        return {v.id: v for v in self.vessels}

    def time_of(self, tick: int) -> float:
        return tick * self.scenario.time.step


def _declared_parameters(fmu: ResolvedFmu) -> dict[str, float]:
    """Start values of the FMU's numeric parameters. Reading an FMU file checks it as the plant
    layer will (archive, description, interface, platform binary), so a broken FMU is reported
    here, in one line, before any agent or log exists."""
    model = fmu.builtin_model
    if model in BUILTIN_MODELS:  # a C model: its variable table says, without building it
        variables = [(v.name, v.causality, v.start) for v in load_spec(model).variables]
    else:
        path = fmu.path if model is None else builtin_fmu(model, fmu.fmi_version, fmu.interface)
        description = describe(path, fmu.interface, fmu.fmi_version).model
        variables = [(v.name, v.causality, v.start) for v in description.modelVariables]
    declared = {}
    for name, causality, start in variables:
        if causality != "parameter" or start is None:
            continue
        try:
            declared[name] = float(start)
        except (TypeError, ValueError):
            continue  # a string or boolean parameter: no number to score against
    return declared


def plant_parameters(fmu: ResolvedFmu) -> dict[str, float]:
    """The values the plant's parameters will have once the scenario's are set: the truth a
    controller's estimates are scored against, so it is always the plant's own."""
    return _declared_parameters(fmu) | dict(fmu.parameters)


def make_plan(scenario: Scenario) -> RunPlan:
    kind = controller_type(scenario.controller.type)
    ids = [v.id for v in scenario.vessels]
    graph = scenario.edge_indices()
    fmus = [resolve_fmu(vessel.fmu, scenario.current.u_c, scenario.current.v_c) for vessel in scenario.vessels]
    settings = [
        scenario.controller_of(index).vessel_settings(scenario, index, plant_parameters(fmu))
        for index, fmu in enumerate(fmus)
    ]
    # A law that may skip messages needs the receivers told the age of what they hold: its run
    # has link models, ideal ones (every message at its tick) where the scenario gives none.
    links = scenario.links
    if links is None and any(kind.skips_messages(controller) for controller in settings):
        links = LinksSpec()
    linked = links is not None
    sizes = {kind.message_size(controller) for controller in settings}
    if len(sizes) > 1:
        raise ValueError(f"the vessels' messages differ in size ({sorted(sizes)}): every vessel must send the same")
    message_size = sizes.pop() if sizes else 0
    edges = graph if message_size else []  # a law that sends nothing has no edges to use
    vessels = []
    for index, vessel in enumerate(scenario.vessels):
        fmu, controller = fmus[index], settings[index]
        neighbours = tuple(ids[j] for j in sorted({j for a, b in edges for j in (a, b) if index in (a, b) and j != index}))
        vessels.append(
            VesselPlan(
                index=index,
                id=vessel.id,
                fmu=fmu,
                initial=vessel.initial.values(),
                path=build_path(vessel.path),
                neighbours=neighbours,
                controller=controller,
                layout=RecordLayout(record_fields(kind.record_fields, neighbours, message_size, ages=linked)),
            )
        )
    directed = tuple((ids[i], ids[j]) for a, b in edges for i, j in ((a, b), (b, a)))
    return RunPlan(
        scenario=scenario,
        controller=kind,
        vessels=tuple(vessels),
        edges=directed,
        links=links.plan(scenario.seed, directed) if links is not None else None,
        fleet=kind.fleet(settings, graph),
        logged_fields=record_fields(kind.record_fields, (), message_size),
        message_size=message_size,
    )
