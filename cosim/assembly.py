"""From a run plan to running parts: each vessel's plant, control law and agent.

Everything an agent needs is taken from (plan, vessel id) alone, so an agent built in this
process and one built in a process on another machine from the same scenario are the same agent.
"""

from __future__ import annotations

from pathlib import Path

from agents.vessel_agent import VESSEL_OUTPUTS, VesselAgent, VesselPlant
from cosim.adapters.vessel import AdaptedVesselPlant, check_start, fmu_frame_state
from cosim.config.resolved import ResolvedFmu
from cosim.fmu.builtin import builtin_fmu
from cosim.plan import RunPlan, VesselPlan
from cosim.plant.description import describe
from cosim.plant.plant import open_plant


def fmu_file(fmu: ResolvedFmu) -> Path:
    """The FMU on disk; the project's own models are built from source on first use."""
    model = fmu.builtin_model
    if model is None:
        return Path(fmu.path)
    return builtin_fmu(model, fmu.fmi_version, fmu.interface)


def _fmu_start_state(vessel: VesselPlan) -> dict[str, float]:
    """The scenario's initial state as the FMU's output slots, in the FMU's frame and units
    (before each port's scale and offset)."""
    adapter = vessel.fmu.adapter
    if adapter is None:
        return dict(zip(VESSEL_OUTPUTS, vessel.initial))
    return fmu_frame_state(adapter, vessel.initial)


def _start_values(vessel: VesselPlan) -> dict[str, float]:
    """Initial state expressed in the FMU's own variables (inverse of the output map), for the
    variables `start_values` names."""
    fmu = vessel.fmu
    if fmu.start_values is None:
        return {}
    state = _fmu_start_state(vessel)
    starts = {}
    for slot, variable in fmu.start_values.items():
        binding = fmu.port_map.outputs.get(slot)
        value = state[slot]
        starts[variable] = (value - binding.offset) / binding.scale if binding is not None else value
    return starts


def _parameters_and_start_values(vessel: VesselPlan, file: Path) -> tuple[dict[str, float], dict[str, float]]:
    """The FMU's parameters, and its start values; a variable that `start_values` names and the
    FMU declares a parameter (an initial heading `psi0`, say) is set as a parameter."""
    fmu = vessel.fmu
    parameters = dict(fmu.parameters)
    starts = _start_values(vessel)
    output_variables = {binding.variable for binding in fmu.port_map.outputs.values()}
    others = [name for name in starts if name not in output_variables]
    if others:
        variables = describe(file, fmu.interface, fmu.fmi_version).variables
        for name in others:
            variable = variables.get(name)
            if variable is not None and variable.causality == "parameter":
                parameters[name] = starts.pop(name)
    return parameters, starts


def open_vessel_plant(vessel: VesselPlan) -> VesselPlant:
    """The vessel's plant as its agent sees it: the bare FMU plant when the FMU speaks the
    canonical signals, else that plant behind its adapter. Either way the canonical outputs
    after initialisation are checked against the scenario's initial state."""
    fmu = vessel.fmu
    file = fmu_file(fmu)
    parameters, starts = _parameters_and_start_values(vessel, file)
    plant = open_plant(
        file,
        inputs=fmu.input_ports,
        outputs=fmu.output_ports,
        port_map=fmu.port_map,
        interface=fmu.interface,
        fmi_version=fmu.fmi_version,
        solver=fmu.solver,
        parameters=parameters,
        start_values=starts,
        instance_name=f"vessel_{vessel.id}",
    )
    variables = {port: binding.variable for port, binding in fmu.port_map.outputs.items()}
    try:
        if fmu.adapter is None:
            actual = dict(zip(VESSEL_OUTPUTS, plant.outputs().tolist()))
            carriers = {port: (variable,) for port, variable in variables.items()}
            check_start(plant, vessel.id, fmu.start_check, vessel.initial, actual, carriers)
            return plant
        return AdaptedVesselPlant(plant, fmu.adapter, vessel.initial, fmu.start_check, vessel.id, variables)
    except BaseException:
        plant.close()
        raise


def build_agent(plan: RunPlan, vessel_id: str) -> VesselAgent:
    vessel = plan.by_id[vessel_id]
    law = plan.controller.build(vessel.controller, vessel.path)
    plant = open_vessel_plant(vessel)
    return VesselAgent(
        vessel.id, plant, law,
        in_neighbours=vessel.neighbours, out_neighbours=vessel.neighbours, layout=vessel.layout,
        step_size=plan.step, final_tick=plan.scenario.steps, control_step=plan.control_step,
        link_ages=plan.links is not None,
    )


def build_agents(plan: RunPlan) -> list[VesselAgent]:
    """Every vessel's agent, plants loaded and checked; all closed again if one fails."""
    agents: list[VesselAgent] = []
    try:
        for vessel_id in plan.ids:
            agents.append(build_agent(plan, vessel_id))
    except BaseException:
        close_agents(agents)
        raise
    return agents


def close_agents(agents: list[VesselAgent]) -> None:
    for agent in agents:
        agent.close()
