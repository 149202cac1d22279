"""A vessel's plant with nothing left to look up: the FMU, how to step it, how its variables map
onto the canonical ports (as the plant layer's own types), and the parameters to set."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.config.fmu import BUILTIN_PREFIX, FmuSpec, PortBindingSpec
from cosim.plant.ports import PortBinding, PortMap
from cosim.plant.solver import SolverSettings


@dataclass(frozen=True)
class ResolvedFmu:
    """One vessel's plant. `parameters` is every FMU parameter to set, the current included
    (under the names `current_parameters` gave)."""

    path: str  # an absolute file path, or "builtin:<model>"
    fmi_version: int | None
    interface: str
    solver: SolverSettings
    port_map: PortMap  # canonical port -> FMU variable, in canonical order
    parameters: Mapping[str, float]

    @property
    def builtin_model(self) -> str | None:
        return self.path[len(BUILTIN_PREFIX):] if self.path.startswith(BUILTIN_PREFIX) else None


def _binding(spec: PortBindingSpec) -> PortBinding:
    return PortBinding(spec.variable, spec.scale, spec.offset)


def resolve_fmu(spec: FmuSpec, u_c: float, v_c: float) -> ResolvedFmu:
    parameters = dict(spec.parameters)
    if spec.current_parameters is not None:
        parameters[spec.current_parameters.u_c] = u_c
        parameters[spec.current_parameters.v_c] = v_c
    ports = spec.port_map
    return ResolvedFmu(
        path=spec.path,
        fmi_version=spec.fmi_version,
        interface=spec.interface,
        solver=SolverSettings(method=spec.solver.method, substeps=spec.solver.substeps, rtol=spec.solver.rtol),
        port_map=PortMap(
            inputs={port: _binding(getattr(ports.inputs, port)) for port in VESSEL_INPUTS},
            outputs={port: _binding(getattr(ports.outputs, port)) for port in VESSEL_OUTPUTS},
        ),
        parameters=MappingProxyType(parameters),
    )
