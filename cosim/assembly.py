"""From a run plan to running parts: each vessel's plant, control law and agent.

Everything an agent needs is taken from (plan, vessel id) alone, so an agent built in this
process and one built in a process on another machine from the same scenario are the same agent.
"""

from __future__ import annotations

from pathlib import Path

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS, VesselAgent
from cosim.config.resolved import ResolvedFmu
from cosim.fmu.build import ensure_fmu
from cosim.plan import RunPlan, VesselPlan
from cosim.plant.plant import Plant, open_plant


def fmu_file(fmu: ResolvedFmu) -> Path:
    """The FMU on disk; the project's own models are built from source on first use."""
    model = fmu.builtin_model
    if model is None:
        return Path(fmu.path)
    return ensure_fmu(model, fmu.fmi_version or 2)


def _start_values(vessel: VesselPlan) -> dict[str, float]:
    """Canonical initial state expressed in the FMU's own variables (inverse of the output map)."""
    starts = {}
    for port, value in zip(VESSEL_OUTPUTS, vessel.initial):
        binding = vessel.fmu.port_map.outputs[port]
        starts[binding.variable] = (value - binding.offset) / binding.scale
    return starts


def open_vessel_plant(vessel: VesselPlan) -> Plant:
    fmu = vessel.fmu
    return open_plant(
        fmu_file(fmu),
        inputs=VESSEL_INPUTS,
        outputs=VESSEL_OUTPUTS,
        port_map=fmu.port_map,
        interface=fmu.interface,
        fmi_version=fmu.fmi_version,
        solver=fmu.solver,
        parameters=dict(fmu.parameters),
        start_values=_start_values(vessel),
        instance_name=f"vessel_{vessel.id}",
    )


def build_agent(plan: RunPlan, vessel_id: str) -> VesselAgent:
    vessel = plan.by_id[vessel_id]
    law = plan.controller.build(vessel.controller, vessel.path)
    plant = open_vessel_plant(vessel)
    return VesselAgent(
        vessel.id, plant, law,
        in_neighbours=vessel.neighbours, out_neighbours=vessel.neighbours, layout=vessel.layout,
        step_size=plan.step, final_tick=plan.scenario.steps,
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
