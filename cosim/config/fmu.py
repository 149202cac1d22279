"""The plant of a vessel as scenario data: which FMU, how to integrate it, how its variables
map onto the canonical vessel ports, and which of its parameters to set.

A relative FMU file path is relative to the scenario file that states it; the loader makes it
absolute before validation, so by the time these models see a path it is either absolute or a
``builtin:<model>`` reference to one of the project's own FMUs (built on demand from `fmus/`).
"""

from __future__ import annotations

import os
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from agents.vessel_agent import VESSEL_INPUTS
from cosim.config.fields import (
    Number,
    PositiveInt,
    PositiveNumber,
    StrictModel,
    Text,
    VariableName,
    expected,
    located,
    suggestion,
)
from cosim.config.messages import display_path
from cosim.fmu.build import BUILTIN_MODELS

BUILTIN_PREFIX = "builtin:"


class PortBindingSpec(StrictModel):
    """One canonical port carried by one FMU variable, with a linear change of units:
    inputs ``fmu_value = scale * canonical + offset``, outputs
    ``canonical = scale * fmu_value + offset`` (it resolves to a `cosim.plant.ports.PortBinding`).
    A bare string is shorthand for ``{variable: <string>}``.
    """

    variable: VariableName
    scale: Number = 1.0
    offset: Number = 0.0

    @classmethod
    def _normalise_input(cls, data: Any) -> Any:
        return {"variable": data} if isinstance(data, str) else data

    @field_validator("scale")
    @classmethod
    def _non_zero(cls, value: float) -> float:
        if value == 0.0:
            raise expected("a non-zero scale")
        return value


def _identity(name: str) -> Any:
    return Field(default_factory=lambda: PortBindingSpec(variable=name))


class InputPorts(StrictModel):
    tau_u: PortBindingSpec = _identity("tau_u")
    tau_v: PortBindingSpec = _identity("tau_v")
    tau_r: PortBindingSpec = _identity("tau_r")


class OutputPorts(StrictModel):
    x: PortBindingSpec = _identity("x")
    y: PortBindingSpec = _identity("y")
    psi: PortBindingSpec = _identity("psi")
    u_r: PortBindingSpec = _identity("u_r")
    v_r: PortBindingSpec = _identity("v_r")
    r: PortBindingSpec = _identity("r")


class PortMapSpec(StrictModel):
    """Canonical port -> FMU variable; ports left out are carried by the variable of their name."""

    inputs: InputPorts = Field(default_factory=InputPorts)
    outputs: OutputPorts = Field(default_factory=OutputPorts)

    @model_validator(mode="after")
    def _inputs_distinct(self) -> PortMapSpec:
        owner: dict[str, str] = {}
        for port in VESSEL_INPUTS:
            variable = getattr(self.inputs, port).variable
            if variable in owner:
                raise located(
                    f"FMU variable {variable!r} already receives {owner[variable]}",
                    ("inputs", port, "variable"),
                )
            owner[variable] = port
        return self


class SolverSpec(StrictModel):
    """Integration of a model-exchange FMU over one macro step (inputs held)."""

    method: Literal["rk4", "cvode"] = "rk4"
    substeps: PositiveInt = 1
    rtol: PositiveNumber = 1.0e-8


class CurrentParameters(StrictModel):
    """FMU parameters that receive the scenario's true current (u_c, v_c)."""

    u_c: VariableName = "u_c"
    v_c: VariableName = "v_c"


class FmuSpec(StrictModel):
    path: Text = "builtin:vessel3dof"
    fmi_version: Literal[2, 3] | None = 2
    interface: Literal["me", "cs", "auto"] = "me"
    solver: SolverSpec = Field(default_factory=SolverSpec)
    port_map: PortMapSpec = Field(default_factory=PortMapSpec)
    parameters: dict[VariableName, Number] = Field(default_factory=dict)
    current_parameters: CurrentParameters | None = Field(default_factory=CurrentParameters)

    @field_validator("path")
    @classmethod
    def _path_exists(cls, value: str) -> str:
        if value.startswith(BUILTIN_PREFIX):
            model = value[len(BUILTIN_PREFIX):]
            available = BUILTIN_MODELS
            if model not in available:
                raise located(
                    f"unknown builtin model {model!r}{suggestion(model, available)}"
                    f" (available: {', '.join(available)})"
                )
            return value
        if not value:
            raise expected("an FMU file or 'builtin:<model>'")
        if not os.path.exists(value):
            raise located(f"FMU file not found: {display_path(value)}")
        return value

    @model_validator(mode="after")
    def _current_not_set_twice(self) -> FmuSpec:
        if self.current_parameters is None:
            return self
        for component in ("u_c", "v_c"):
            name = getattr(self.current_parameters, component)
            if name in self.parameters:
                raise located(
                    f"FMU parameter {name!r} receives current.{component} through "
                    f"current_parameters; set current.{component} instead",
                    ("parameters", name),
                )
        return self

    @property
    def builtin_model(self) -> str | None:
        """The model name of a ``builtin:`` reference, None for an FMU file."""
        return self.path[len(BUILTIN_PREFIX):] if self.path.startswith(BUILTIN_PREFIX) else None
