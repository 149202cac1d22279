"""A vessel's plant with nothing left to look up: the FMU, how to step it, how its variables map
onto the plant's ports (as the plant layer's own types), the adapter between those ports and the
canonical signals when the FMU needs one, the parameters to set, and where the initial state goes."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.adapters.estimators import DifferenceSettings, KalmanSettings
from cosim.adapters.frames import ANGLE_UNITS, FRAMES
from cosim.adapters.vessel import AdapterSettings, StartCheck
from cosim.config.fmu import (
    BUILTIN_PREFIX,
    DifferenceEstimatorSpec,
    FmuSpec,
    KalmanEstimatorSpec,
    PortBindingSpec,
    PortMapSpec,
)
from cosim.plant.ports import PortBinding, PortMap
from cosim.plant.solver import SolverSettings


@dataclass(frozen=True)
class ResolvedFmu:
    """One vessel's plant. `parameters` is every FMU parameter to set, the current included
    (under the names `current_parameters` gave, in the FMU's frame).

    The generic plant is opened with ports `input_ports` and `output_ports`, carried by
    `port_map`. Without an adapter they are the canonical signals; with one they are the FMU's
    own signals (its frame's slots, or the allocation's variables) and `adapter` maps them.
    `start_values` maps an output slot to the FMU variable that receives its initial value
    (None: nothing is written)."""

    path: str  # an absolute file path, or "builtin:<model>"
    fmi_version: int | None
    interface: str
    solver: SolverSettings
    port_map: PortMap
    parameters: Mapping[str, float]
    input_ports: tuple[str, ...] = VESSEL_INPUTS
    output_ports: tuple[str, ...] = VESSEL_OUTPUTS
    adapter: AdapterSettings | None = None
    start_values: Mapping[str, str] | None = None
    start_check: StartCheck = "error"

    @property
    def builtin_model(self) -> str | None:
        return self.path[len(BUILTIN_PREFIX):] if self.path.startswith(BUILTIN_PREFIX) else None


def _binding(spec: PortBindingSpec) -> PortBinding:
    return PortBinding(spec.variable, spec.scale, spec.offset)


def allocation_port(index: int) -> str:
    """The plant's name for the FMU input in row `index` of an allocation matrix."""
    return f"allocation[{index}]"


def _adapter(ports: PortMapSpec, u_c: float, v_c: float, given: tuple[str, ...]) -> AdapterSettings:
    estimator = ports.velocity_estimator
    if isinstance(estimator, KalmanEstimatorSpec):
        estimator_settings: KalmanSettings | DifferenceSettings | None = KalmanSettings(
            position_process=estimator.process_noise.position,
            heading_process=estimator.process_noise.heading,
            position_measurement=estimator.measurement_noise.position,
            heading_measurement=estimator.measurement_noise.heading,
        )
    elif isinstance(estimator, DifferenceEstimatorSpec):
        estimator_settings = DifferenceSettings(time_constant=estimator.time_constant)
    else:
        estimator_settings = None
    return AdapterSettings(
        frame=FRAMES[ports.frame],
        angle_unit=ANGLE_UNITS[ports.angle_unit],
        input_frame=ports.input_frame,
        input_matrix=ports.allocation.input_matrix() if ports.allocation is not None else None,
        velocity_frame=ports.velocity_frame,
        given=given,
        estimator=estimator_settings,
        current=(u_c, v_c) if ports.subtract_current else None,
    )


def resolve_fmu(spec: FmuSpec, u_c: float, v_c: float) -> ResolvedFmu:
    ports = spec.port_map
    adapter = None
    if ports.needs_adapter:
        given = tuple(slot for slot in VESSEL_OUTPUTS if getattr(ports.outputs, slot) is not None)
        adapter = _adapter(ports, u_c, v_c, given)
        if ports.allocation is not None:
            variables = ports.allocation.variables
            input_ports = tuple(allocation_port(i) for i in range(len(variables)))
            inputs = {port: _binding(b) for port, b in zip(input_ports, variables)}
        else:
            input_ports = VESSEL_INPUTS
            inputs = {port: _binding(getattr(ports.inputs, port)) for port in VESSEL_INPUTS}
        output_ports = given
        current = adapter.frame.vector_to_fmu(u_c, v_c)  # current_parameters are in the FMU's frame
    else:
        input_ports, output_ports = VESSEL_INPUTS, VESSEL_OUTPUTS
        inputs = {port: _binding(getattr(ports.inputs, port)) for port in VESSEL_INPUTS}
        current = (u_c, v_c)
    outputs = {port: _binding(getattr(ports.outputs, port)) for port in output_ports}

    parameters = dict(spec.parameters)
    if spec.current_parameters is not None:
        parameters[spec.current_parameters.u_c] = current[0]
        parameters[spec.current_parameters.v_c] = current[1]
    if spec.start_values == "outputs":
        start_values: dict[str, str] | None = {port: outputs[port].variable for port in output_ports}
    elif spec.start_values == "none":
        start_values = None
    else:
        start_values = dict(spec.start_values)
    return ResolvedFmu(
        path=spec.path,
        fmi_version=spec.fmi_version,
        interface=spec.interface,
        solver=SolverSettings(method=spec.solver.method, substeps=spec.solver.substeps,
                              rtol=spec.solver.rtol, atol=spec.solver.atol),
        port_map=PortMap(inputs=inputs, outputs=outputs),
        parameters=MappingProxyType(parameters),
        input_ports=input_ports,
        output_ports=output_ports,
        adapter=adapter,
        start_values=MappingProxyType(start_values) if start_values is not None else None,
        start_check=spec.start_check,
    )
