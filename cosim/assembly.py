"""From a validated scenario to running parts: plants, control laws and vessel agents.

Everything an agent needs is derived from (scenario, vessel index) alone, so an agent built in
this process and one built in a process on another machine are the same agent.
"""

from __future__ import annotations

from pathlib import Path

from agents.registry import law_kind
from agents.vessel_agent import VesselAgent, record_fields
from cosim.config import Scenario
from cosim.config.resolved import ResolvedFmu, ResolvedVessel
from cosim.fmu.build import ensure_fmu
from cosim.plant import VESSEL_INPUTS, VESSEL_OUTPUTS, Plant, PortBinding, PortMap, SolverSpec, open_plant
from cosim.records import RecordLayout


def fmu_file(fmu: ResolvedFmu) -> Path:
    """The FMU on disk; the project's own models are built from source on first use."""
    model = fmu.builtin_model
    if model is None:
        return Path(fmu.path)
    return ensure_fmu(model, fmu.fmi_version or 2)


def _start_values(vessel: ResolvedVessel) -> dict[str, float]:
    """Canonical initial state expressed in the FMU's own variables (inverse of the output map)."""
    starts = {}
    for port, value in zip(VESSEL_OUTPUTS, vessel.initial.values()):
        binding = vessel.fmu.outputs[port]
        starts[binding.variable] = (value - binding.offset) / binding.scale
    return starts


def open_vessel_plant(vessel: ResolvedVessel, start_time: float = 0.0) -> Plant:
    fmu = vessel.fmu
    port_map = PortMap(
        inputs={p: PortBinding(b.variable, b.scale, b.offset) for p, b in fmu.inputs.items()},
        outputs={p: PortBinding(b.variable, b.scale, b.offset) for p, b in fmu.outputs.items()},
    )
    return open_plant(
        fmu_file(fmu),
        inputs=VESSEL_INPUTS,
        outputs=VESSEL_OUTPUTS,
        port_map=port_map,
        interface=fmu.interface,
        fmi_version=fmu.fmi_version,
        solver=SolverSpec(method=fmu.solver.method, substeps=fmu.solver.substeps, rtol=fmu.solver.rtol),
        parameters=dict(fmu.parameters),
        start_values=_start_values(vessel),
        start_time=start_time,
        instance_name=f"vessel_{vessel.id}",
    )


def neighbour_ids(scenario: Scenario, vessel: ResolvedVessel) -> tuple[str, ...]:
    """Neighbours in vessel order: the order the cooperation sum runs in, on every transport."""
    return tuple(scenario.vessels[j].id for j in vessel.neighbours)


def build_agent(scenario: Scenario, index: int) -> VesselAgent:
    vessel = scenario.resolved_vessels()[index]
    law = law_kind(scenario.controller.type).build(scenario, index)
    plant = open_vessel_plant(vessel)
    neighbours = neighbour_ids(scenario, vessel)
    return VesselAgent(
        vessel.id, plant, law,
        in_neighbours=neighbours, out_neighbours=neighbours,
        step_size=scenario.time.step, final_tick=scenario.steps,
    )


def record_layouts(scenario: Scenario) -> dict[str, RecordLayout]:
    """Every agent's record layout, known to the orchestrator without hosting any agent."""
    kind = law_kind(scenario.controller.type)
    layouts = {}
    for vessel in scenario.resolved_vessels():
        fields = record_fields(kind.record_fields, neighbour_ids(scenario, vessel), kind.message_size)
        layouts[vessel.id] = RecordLayout(fields)
    return layouts
