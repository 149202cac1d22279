"""The plant: any FMU on disk behind one macro-step interface with canonical ports.

``open_plant`` checks the FMU against the request (description.py), loads and initialises it
(fmi_access.py), and picks the stepping algorithm: RK4 or CVode for model exchange
(me_rk4.py, me_cvode.py), doStep for co-simulation (cs.py). ``Plant.step`` holds the inputs
over [t, t + h] and returns the outputs at t + h.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal, Protocol

import numpy as np

from cosim.errors import ConfigError, FmuError
from cosim.plant.cs import CsStepper
from cosim.plant.description import FmuDescription, describe
from cosim.plant.events import event_iteration
from cosim.plant.fmi_access import FmiAccess, RealBlock, open_access
from cosim.plant.me_cvode import CvodeStepper
from cosim.plant.me_rk4 import Rk4Stepper
from cosim.plant.ports import PortBinding, PortMap
from cosim.plant.solver import SolverSettings

_TIME_TOLERANCE = 1e-9


class Stepper(Protocol):
    def advance(self, t0: float, t1: float) -> None: ...


class _Ports:
    """Canonical values <-> FMU values for one direction, with a fast path for identity."""

    def __init__(self, bindings: Sequence[PortBinding], block: RealBlock) -> None:
        self.block = block
        self.identity = all(b.is_identity for b in bindings)
        self.scale = np.array([b.scale for b in bindings], dtype=np.float64)
        self.offset = np.array([b.offset for b in bindings], dtype=np.float64)
        self.canonical = np.zeros(len(bindings))


class Plant:
    """One FMU stepped in macro steps. Use as a context manager, or call ``close``."""

    def __init__(
        self,
        description: FmuDescription,
        access: FmiAccess,
        stepper: Stepper,
        input_names: Sequence[str],
        output_names: Sequence[str],
        inputs: _Ports,
        outputs: _Ports,
        start_time: float,
    ) -> None:
        self._description = description
        self._access = access
        self.input_names = tuple(input_names)
        self.output_names = tuple(output_names)
        self._in = inputs
        self._out = outputs
        self._time = float(start_time)
        self._input_count = len(self.input_names)
        # what every step touches, one attribute away
        self._in_identity, self._in_values = inputs.identity, inputs.block.values
        self._out_identity, self._out_view = outputs.identity, outputs.block.view
        self._advance = stepper.advance
        self._closed = False
        self._failure: FmuError | None = None
        self._unusable = False  # closed or failed: checked on every step, so one flag

    # -- what it is -------------------------------------------------------------------

    @property
    def path(self) -> Path:
        return self._description.path

    @property
    def fmi_version(self) -> int:
        return self._description.version

    @property
    def interface(self) -> Literal["me", "cs"]:
        return self._description.kind

    @property
    def time(self) -> float:
        return self._time

    # -- stepping ---------------------------------------------------------------------

    def outputs(self) -> np.ndarray:
        """Canonical outputs now. The array is a buffer the plant reuses: copy it to keep it."""
        self._usable()
        try:
            self._access.read_reals(self._out.block)
        except FmuError as failure:
            self._fail(failure)
            raise
        return self._canonical_outputs()

    def step(self, t: float, h: float, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """Hold ``inputs`` (canonical order) over [t, t + h]; return the outputs at t + h.

        ``t`` must be the plant's time (to 1e-9 relative, absolute near 0): anything else is a
        programming error (ValueError). The returned array is a buffer the plant reuses on the
        next call: copy it to keep it.
        """
        now = self._time
        if (t != now and not abs(t - now) <= _TIME_TOLERANCE * max(1.0, abs(now))) or not h > 0.0:
            self._bad_step(t, h)
        if len(inputs) != self._input_count:
            self._bad_inputs(inputs)
        if self._unusable:
            self._usable()
        if self._in_identity:
            self._in_values[:] = inputs
        else:
            np.multiply(inputs, self._in.scale, out=self._in.block.view)
            self._in.block.view += self._in.offset
        t1 = t + h
        access = self._access
        try:
            access.write_reals(self._in.block)
            self._advance(now, t1)
            access.read_reals(self._out.block)
        except FmuError as failure:
            self._fail(failure)
            raise
        self._time = t1
        if self._out_identity:
            return self._out_view
        return self._canonical_outputs()

    def _bad_step(self, t: float, h: float) -> None:
        if not h > 0.0:
            raise ValueError(f"{self.path}: step size must be positive, got h={h!r}")
        raise ValueError(f"{self.path}: step starts at t={t!r} but the plant is at t={self._time!r}")

    def _bad_inputs(self, inputs: Sequence[float] | np.ndarray) -> None:
        raise ValueError(
            f"{self.path}: expected {self._input_count} inputs {self.input_names}, got {len(inputs)}"
        )

    def _canonical_outputs(self) -> np.ndarray:
        port = self._out
        if port.identity:
            return port.block.view
        np.multiply(port.block.view, port.scale, out=port.canonical)
        port.canonical += port.offset
        return port.canonical

    def _fail(self, failure: FmuError) -> None:
        self._failure = failure
        self._unusable = True

    def _usable(self) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: the plant is closed")
        if self._failure is not None:
            earlier = str(self._failure).removeprefix(f"{self.path}: ")
            raise FmuError(f"{self.path}: the plant cannot go on after its FMU failed: {earlier}")

    # -- variables by the FMU's own names ------------------------------------------------

    def get_variable(self, name: str) -> float | int | bool:
        """Current value of any numeric FMU variable, by its name in the FMU (slow path)."""
        self._usable()
        return self._access.get_value(self._description.variable(name, "asked for"))

    # -- life cycle -------------------------------------------------------------------

    def close(self) -> None:
        """Free the FMU and its files. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._unusable = True
        self._access.close()

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_plant(
    fmu_path: str | Path,
    *,
    inputs: Sequence[str],
    outputs: Sequence[str],
    port_map: PortMap | None = None,
    interface: Literal["auto", "me", "cs"] = "auto",
    fmi_version: Literal[2, 3] | None = None,
    solver: SolverSettings = SolverSettings(),
    parameters: Mapping[str, float] | None = None,
    start_values: Mapping[str, float] | None = None,
    start_time: float = 0.0,
    instance_name: str = "plant",
) -> Plant:
    """Load, check and initialise an FMU as a plant with the given canonical ports.

    ``interface="auto"`` prefers model exchange. ``fmi_version`` None accepts the FMU's own
    version. ``parameters`` and ``start_values`` use the FMU's variable names. Every problem
    with the FMU or the request raises a one-line FmuError naming the file.
    """
    description = describe(fmu_path, interface, fmi_version)
    port_map = port_map if port_map is not None else PortMap.identity(inputs, outputs)
    input_bindings = _bindings(description, port_map.inputs, inputs, "input")
    output_bindings = _bindings(description, port_map.outputs, outputs, "output")
    input_vrs = [description.port_variable(n, b.variable, "input").valueReference for n, b in zip(inputs, input_bindings)]
    output_vrs = [description.port_variable(n, b.variable, "output").valueReference for n, b in zip(outputs, output_bindings)]
    values = [(description.parameter(n), v) for n, v in (parameters or {}).items()]
    values += [(description.start_variable(n), v) for n, v in (start_values or {}).items()]

    access = open_access(description, instance_name)
    try:
        access.initialize(start_time, values)
        stepper = _stepper(description, access, solver, start_time)
        plant = Plant(
            description, access, stepper, inputs, outputs,
            _Ports(input_bindings, access.real_block(input_vrs)),
            _Ports(output_bindings, access.real_block(output_vrs)),
            start_time,
        )
        plant.outputs()
        return plant
    except BaseException:
        access.close()
        raise


def _bindings(
    description: FmuDescription, bindings: Mapping[str, PortBinding], names: Sequence[str], direction: str
) -> list[PortBinding]:
    missing = [n for n in names if n not in bindings]
    if missing:
        raise ConfigError(f"{description.path}: the port map has no binding for canonical {direction} {missing[0]!r}")
    if len(set(names)) != len(names):
        raise ConfigError(f"{description.path}: canonical {direction}s are listed twice: {tuple(names)}")
    return [bindings[n] for n in names]


def _stepper(description: FmuDescription, access: FmiAccess, solver: SolverSettings, start_time: float) -> Stepper:
    if description.kind == "cs":
        return CsStepper(access)
    next_time_event = event_iteration(access)  # the FMU leaves initialization in event mode
    if solver.method == "rk4":
        return Rk4Stepper(access, solver, next_time_event)
    return CvodeStepper(access, solver, start_time, next_time_event)
