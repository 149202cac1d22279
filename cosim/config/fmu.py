"""The plant of a vessel as scenario data: which FMU, how to integrate it, how its variables
map onto the canonical vessel ports, and which of its parameters to set.

A relative FMU file path is relative to the scenario file that states it; the loader makes it
absolute before validation, so by the time these models see a path it is either absolute or a
``builtin:<model>`` reference to one of the project's own FMUs (built on demand from `fmus/`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, SerializeAsAny, WrapValidator, field_validator, model_validator

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.config.fields import (
    Flag,
    NonNegativeNumber,
    Number,
    PositiveInt,
    PositiveNumber,
    StrictModel,
    Text,
    VariableName,
    expected,
    is_number,
    located,
    model_for_type,
    suggestion,
    unknown_key,
)
from cosim.config.messages import display_path, show
from cosim.fmu.builtin import BUILTIN_FMUS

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
    """The FMU's three force inputs, in its frame (`PortMapSpec.frame`, `input_frame`)."""

    tau_u: PortBindingSpec = _identity("tau_u")
    tau_v: PortBindingSpec = _identity("tau_v")
    tau_r: PortBindingSpec = _identity("tau_r")


POSE_SLOTS = ("x", "y", "psi")


class OutputPorts(StrictModel):
    """The FMU's outputs, in its frame; a velocity set to null is not given by the FMU and is
    estimated from the pose (`PortMapSpec.velocity_estimator`)."""

    x: PortBindingSpec = _identity("x")
    y: PortBindingSpec = _identity("y")
    psi: PortBindingSpec = _identity("psi")
    u_r: PortBindingSpec | None = _identity("u_r")
    v_r: PortBindingSpec | None = _identity("v_r")
    r: PortBindingSpec | None = _identity("r")

    @classmethod
    def _normalise_input(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            for slot in POSE_SLOTS:
                if slot in data and data[slot] is None:
                    raise located(
                        "the FMU must give x, y and psi: only u_r, v_r and r can be estimated (null)", (slot,)
                    )
        return data

    @model_validator(mode="after")
    def _sway_with_surge(self) -> OutputPorts:
        if (self.u_r is None) != (self.v_r is None):
            given = "u_r" if self.v_r is None else "v_r"
            missing = "v_r" if self.v_r is None else "u_r"
            raise located(f"u_r and v_r are given or estimated together: {given} is given, {missing} is null", (missing,))
        return self

    @property
    def estimated(self) -> tuple[str, ...]:
        return tuple(slot for slot in VESSEL_OUTPUTS if getattr(self, slot) is None)


def _matrix(value: object, rows: int | None, columns: int | None, what: str) -> object:
    """A list of `rows` rows of `columns` finite numbers (None: any count, at least one)."""
    if (
        not isinstance(value, (list, tuple))
        or not value
        or (rows is not None and len(value) != rows)
        or not all(isinstance(row, (list, tuple)) and row for row in value)
        or not all(is_number(x) for row in value for x in row)
    ):
        raise expected(what)
    width = len(value[0]) if columns is None else columns
    if any(len(row) != width for row in value):
        raise expected(what)
    return value


Matrix = tuple[tuple[Number, ...], ...]
#: m rows of 3: FMU inputs = matrix (tau_u, tau_v, tau_r) in the FMU's frame.
AllocationMatrix = Annotated[
    Matrix, BeforeValidator(lambda v: _matrix(v, None, 3, "a matrix of m rows of 3 numbers (FMU inputs x forces)"))
]
#: 3 rows of m: the forces (tau_u, tau_v, tau_r) the m FMU inputs make, tau = T f.
ThrustConfiguration = Annotated[
    Matrix,
    BeforeValidator(lambda v: _matrix(v, 3, None, "a matrix of 3 rows (tau_u, tau_v, tau_r) of m numbers")),
]


class AllocationSpec(StrictModel):
    """FMU inputs made from the three forces by a matrix: ``f = matrix tau`` (m x 3), or the
    pseudo-inverse of a thrust configuration ``tau = T f`` (3 x m); then each variable's scale
    and offset, as for a port."""

    variables: tuple[PortBindingSpec, ...]
    matrix: AllocationMatrix | None = None
    thrust_configuration: ThrustConfiguration | None = None

    @field_validator("variables", mode="before")
    @classmethod
    def _some(cls, value: Any) -> Any:
        if not isinstance(value, (list, tuple)) or not value:
            raise expected("a list of the FMU's input variables, one per matrix row")
        return value

    @model_validator(mode="after")
    def _one_consistent_matrix(self) -> AllocationSpec:
        if (self.matrix is None) == (self.thrust_configuration is None):
            raise located("give exactly one of 'matrix' or 'thrust_configuration'")
        count = len(self.variables)
        if self.matrix is not None and len(self.matrix) != count:
            raise located(f"expected {count} rows, one per variable, got {len(self.matrix)}", ("matrix",))
        if self.thrust_configuration is not None:
            if len(self.thrust_configuration[0]) != count:
                raise located(
                    f"expected {count} columns, one per variable, got {len(self.thrust_configuration[0])}",
                    ("thrust_configuration",),
                )
            if np.linalg.matrix_rank(np.array(self.thrust_configuration)) == 0:
                raise located("the thrusters make no force at all (a zero matrix)", ("thrust_configuration",))
        return self

    def input_matrix(self) -> tuple[tuple[float, float, float], ...]:
        """The m x 3 matrix taking (tau_u, tau_v, tau_r) to the FMU's m inputs. For a thrust
        configuration T it is pinv(T): T pinv(T) tau = tau for every tau T can make (all of them
        when T has rank 3); otherwise the least-squares projection onto what T can make."""
        if self.matrix is not None:
            return tuple((float(a), float(b), float(c)) for a, b, c in self.matrix)
        inverse = np.linalg.pinv(np.array(self.thrust_configuration, dtype=np.float64))
        return tuple((float(a), float(b), float(c)) for a, b, c in inverse)


class PoseNoise(StrictModel):
    """One noise figure for x and y (`position`) and one for psi (`heading`)."""

    position: PositiveNumber
    heading: PositiveNumber


class KalmanEstimatorSpec(StrictModel):
    """Constant-velocity Kalman filters on x, y and psi (cosim/adapters/estimators.py)."""

    type: Literal["kalman"] = "kalman"
    process_noise: PoseNoise = Field(default_factory=lambda: PoseNoise(position=1.0, heading=0.1))
    measurement_noise: PoseNoise = Field(default_factory=lambda: PoseNoise(position=0.01, heading=0.001))


class DifferenceEstimatorSpec(StrictModel):
    """Backward differences of the pose through a first-order low-pass filter."""

    type: Literal["difference"] = "difference"
    time_constant: NonNegativeNumber = 0.0  # s; 0: the raw difference


ESTIMATOR_TYPES: dict[str, type[StrictModel]] = {"kalman": KalmanEstimatorSpec, "difference": DifferenceEstimatorSpec}


def _choose_estimator(value: Any, handler: Any) -> Any:
    if isinstance(value, (KalmanEstimatorSpec, DifferenceEstimatorSpec)):
        return value
    what = "a velocity estimator: a mapping with a 'type' key"
    return model_for_type(value, ESTIMATOR_TYPES, what).model_validate(value)


EstimatorSpec = Annotated[
    SerializeAsAny[KalmanEstimatorSpec | DifferenceEstimatorSpec], WrapValidator(_choose_estimator)
]


class PortMapSpec(StrictModel):
    """Canonical signals <-> the FMU's variables. Ports left out are carried by the variable of
    their name. The port keys name the FMU's own signals in its frame (`frame`, `angle_unit`,
    `input_frame`, `velocity_frame`); with every one of those at its default they are the
    canonical signals themselves, and the plant needs no adapter."""

    frame: Literal["paper", "ned"] = "paper"
    angle_unit: Literal["rad", "deg"] = "rad"
    input_frame: Literal["body", "inertial"] = "body"
    velocity_frame: Literal["body", "inertial"] = "body"
    inputs: InputPorts | None = Field(default_factory=InputPorts)
    allocation: AllocationSpec | None = None
    outputs: OutputPorts = Field(default_factory=OutputPorts)
    velocity_estimator: EstimatorSpec | None = None
    subtract_current: Flag = False
    wrapped_heading: Flag = False  # the FMU wraps its heading (to [0, 360) deg, say): make it continuous

    @model_validator(mode="after")
    def _consistent(self) -> PortMapSpec:
        if self.allocation is not None:
            if self.inputs is not None and "inputs" in self.model_fields_set:
                raise located("give either inputs or allocation, not both (set inputs: null)", ("inputs",))
            object.__setattr__(self, "inputs", None)
        elif self.inputs is None:
            raise located("expected the FMU's input ports (or an allocation), got null", ("inputs",))
        self._inputs_distinct()
        estimated = self.outputs.estimated
        if estimated and self.velocity_estimator is None:
            raise located(
                f"outputs.{estimated[0]} is null (not given by the FMU) but no velocity_estimator is set",
                ("velocity_estimator",),
            )
        if not estimated and self.velocity_estimator is not None:
            raise located(
                "the FMU gives every velocity: set outputs u_r, v_r or r to null to estimate them",
                ("velocity_estimator",),
            )
        if self.velocity_frame == "inertial" and self.outputs.u_r is None:
            raise located("u_r and v_r are estimated: there is no FMU velocity to read as inertial", ("velocity_frame",))
        return self

    def _inputs_distinct(self) -> None:
        if self.inputs is not None:
            bindings = [((port,), getattr(self.inputs, port).variable, port) for port in VESSEL_INPUTS]
            where = "inputs"
        else:
            bindings = [((i,), b.variable, f"allocation.variables[{i}]") for i, b in enumerate(self.allocation.variables)]
            where = "allocation"
        owner: dict[str, str] = {}
        for at, variable, name in bindings:
            if variable in owner:
                at = (*at, "variable") if where == "inputs" else ("variables", *at)
                raise located(f"FMU variable {variable!r} already receives {owner[variable]}", (where, *at))
            owner[variable] = name

    @property
    def needs_adapter(self) -> bool:
        """Whether anything beyond per-port scale and offset is asked for."""
        return (
            self.frame != "paper"
            or self.angle_unit != "rad"
            or self.input_frame != "body"
            or self.velocity_frame != "body"
            or self.allocation is not None
            or self.velocity_estimator is not None
            or self.subtract_current
            or self.wrapped_heading
        )


class SolverSpec(StrictModel):
    """Integration of a model-exchange FMU over one macro step (inputs held)."""

    method: Literal["rk4", "cvode"] = "rk4"
    substeps: PositiveInt = 1
    rtol: PositiveNumber = 1.0e-8
    atol: PositiveNumber | None = None  # per unit of a state's nominal; default rtol / 100


class CurrentParameters(StrictModel):
    """FMU parameters that receive the scenario's true current (u_c, v_c), in the FMU's frame:
    with ``port_map.frame: ned``, u_c receives the component along the FMU's x axis (north)."""

    u_c: VariableName = "u_c"
    v_c: VariableName = "v_c"


def _start_values(value: Any) -> Any:
    if isinstance(value, str) and value in ("outputs", "none"):
        return value
    if not isinstance(value, Mapping) or not value:
        raise expected("'outputs', 'none' or a mapping of output slots (x, y, psi, ...) to FMU variables")
    for slot, variable in value.items():
        if slot not in VESSEL_OUTPUTS:
            raise unknown_key(slot, VESSEL_OUTPUTS)
        if not isinstance(variable, str) or not variable.strip() or variable != variable.strip():
            raise located(f"expected an FMU variable name, got {show(variable)}", (slot,))
    return value


#: Where the scenario's initial state goes: the start values of the output variables, nowhere,
#: or the named variables (parameters or start values), each slot in its output's frame and units.
StartValues = Annotated[Literal["outputs", "none"] | dict[str, str], BeforeValidator(_start_values)]


class FmuSpec(StrictModel):
    path: Text = "builtin:vessel3dof"
    fmi_version: Literal[1, 2, 3] | None = 2
    interface: Literal["me", "cs", "auto"] = "me"
    solver: SolverSpec = Field(default_factory=SolverSpec)
    port_map: PortMapSpec = Field(default_factory=PortMapSpec)
    parameters: dict[VariableName, Number] = Field(default_factory=dict)
    current_parameters: CurrentParameters | None = Field(default_factory=CurrentParameters)
    start_values: StartValues = "outputs"
    start_check: Literal["error", "warn", "accept"] = "error"

    @field_validator("path")
    @classmethod
    def _path_exists(cls, value: str) -> str:
        if value.startswith(BUILTIN_PREFIX):
            model = value[len(BUILTIN_PREFIX):]
            available = BUILTIN_FMUS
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

    @model_validator(mode="after")
    def _start_values_not_set_twice(self) -> FmuSpec:
        if isinstance(self.start_values, dict):
            for slot, name in self.start_values.items():
                if name in self.parameters:
                    raise located(
                        f"FMU variable {name!r} receives the initial {slot} through start_values; "
                        f"set the vessel's initial.{slot} instead",
                        ("parameters", name),
                    )
        return self

    @property
    def builtin_model(self) -> str | None:
        """The model name of a ``builtin:`` reference, None for an FMU file."""
        return self.path[len(BUILTIN_PREFIX):] if self.path.startswith(BUILTIN_PREFIX) else None
