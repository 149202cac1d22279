"""Per-vessel views of a scenario with nothing left to look up: what plants and agents build from."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from cosim.config.fmu import CANONICAL_INPUTS, CANONICAL_OUTPUTS, BUILTIN_PREFIX, FmuSpec, PortBinding, SolverSpec
from cosim.config.paths import PathSpecBase, build_path

if TYPE_CHECKING:
    from agents.paths import DesiredPath
    from cosim.config.scenario import InitialState


@dataclass(frozen=True)
class ResolvedFmu:
    """One vessel's plant. `parameters` is every FMU parameter to set, the current included
    (under the names `current_parameters` gave)."""

    path: str  # an absolute file path, or "builtin:<model>"
    fmi_version: int | None
    interface: str
    solver: SolverSpec
    inputs: Mapping[str, PortBinding]  # canonical input -> FMU variable, in canonical order
    outputs: Mapping[str, PortBinding]  # canonical output -> FMU variable, in canonical order
    parameters: Mapping[str, float]

    @property
    def builtin_model(self) -> str | None:
        return self.path[len(BUILTIN_PREFIX):] if self.path.startswith(BUILTIN_PREFIX) else None


def resolve_fmu(spec: FmuSpec, u_c: float, v_c: float) -> ResolvedFmu:
    parameters = dict(spec.parameters)
    if spec.current_parameters is not None:
        parameters[spec.current_parameters.u_c] = u_c
        parameters[spec.current_parameters.v_c] = v_c
    return ResolvedFmu(
        path=spec.path,
        fmi_version=spec.fmi_version,
        interface=spec.interface,
        solver=spec.solver,
        inputs=MappingProxyType({p: getattr(spec.port_map.inputs, p) for p in CANONICAL_INPUTS}),
        outputs=MappingProxyType({p: getattr(spec.port_map.outputs, p) for p in CANONICAL_OUTPUTS}),
        parameters=MappingProxyType(parameters),
    )


@dataclass(frozen=True)
class ResolvedVessel:
    index: int  # position in `vessels`, the numbering of edge_indices()
    id: str
    path: PathSpecBase
    R: float
    initial: InitialState  # canonical plant start values
    fmu: ResolvedFmu
    neighbours: tuple[int, ...]  # indices, sorted
    controller: Any  # what the controller spec resolved (CpfVesselSettings for "cpf")

    def build_path(self) -> DesiredPath:
        return build_path(self.path)
