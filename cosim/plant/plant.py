"""The plant: any FMU on disk behind one macro-step interface with canonical ports.

``open_plant`` checks the FMU against the request (description.py), loads and initialises it
(fmi_access.py), and picks the stepping algorithm: RK4 or CVode for model exchange
(me_rk4.py, me_cvode.py), doStep for co-simulation (cs.py). ``Plant.step`` holds the inputs
over [t, t + h] and returns the outputs at t + h.

Discrete inputs of a model-exchange FMU are set in event mode, as FMI prescribes: when their
values change, the stepper enters event mode at the step's start, sets them and runs the event
iteration. A step whose outputs or states are not finite (an explicit method blowing up on a
stiff FMU) fails with an error naming the variable, the plant and the time: one check of the
outputs' sum per step, searched in detail only when it fails.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from math import inf, isfinite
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


class MeStepper(Stepper, Protocol):
    def external_event(self, in_event_mode: Callable[[], None]) -> None: ...


def _doubles(block: RealBlock) -> memoryview:
    """The block's values as a memoryview of doubles: sum() over it is the cheapest scan."""
    return memoryview(block.values).cast("B").cast("d")


class _Ports:
    """Canonical values <-> FMU values for one direction, with a fast path for identity."""

    def __init__(self, bindings: Sequence[PortBinding], block: RealBlock, canonical: Sequence[str] = ()) -> None:
        self.block = block
        # each port as errors name it: the FMU's variable, and the canonical name where it differs
        self.names = [
            repr(b.variable) if b.variable == name else f"{b.variable!r} (canonical {name!r})"
            for b, name in zip(bindings, canonical)
        ]
        self.identity = all(b.is_identity for b in bindings)
        self.scale = np.array([b.scale for b in bindings], dtype=np.float64)
        self.offset = np.array([b.offset for b in bindings], dtype=np.float64)
        self.canonical = np.zeros(len(bindings))


class _EventModeInputs:
    """The inputs of a model-exchange FMU that has discrete ones. The continuous inputs are
    written as usual before each macro step; the discrete ones, which FMI lets change in event
    mode only, through an event the stepper runs at the step's start, and only when their
    values changed (the first step always sets them)."""

    def __init__(self, access: FmiAccess, block: RealBlock, discrete: Sequence[bool]) -> None:
        self.access = access
        self.values = block.values
        vrs = list(block.vrs)
        self.continuous_at = [i for i, d in enumerate(discrete) if not d]
        self.discrete_at = [i for i, d in enumerate(discrete) if d]
        self.continuous = access.real_block([vrs[i] for i in self.continuous_at])
        self.discrete = access.real_block([vrs[i] for i in self.discrete_at])
        self.stepper: MeStepper | None = None
        self.last: list[float] | None = None  # the discrete inputs last set

    def write(self) -> None:
        values = self.values
        if self.continuous_at:
            self.continuous.values[:] = [values[i] for i in self.continuous_at]
            self.access.write_reals(self.continuous)
        discrete = [values[i] for i in self.discrete_at]
        if discrete != self.last:
            self.discrete.values[:] = discrete
            assert self.stepper is not None
            self.stepper.external_event(self._set_discrete)
            self.last = discrete

    def _set_discrete(self) -> None:
        self.access.write_reals(self.discrete)


def _write_nothing(block: RealBlock) -> None:
    """In place of FmiAccess.write_reals where _EventModeInputs writes the inputs."""


def _writing_first(inputs: _EventModeInputs, advance: Callable[[float, float], None]) -> Callable[[float, float], None]:
    def write_and_advance(t0: float, t1: float) -> None:
        inputs.write()
        advance(t0, t1)

    return write_and_advance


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
        instance_name: str = "plant",
        event_mode_inputs: _EventModeInputs | None = None,
        stop_time: float | None = None,
    ) -> None:
        self._description = description
        self._access = access
        self.instance_name = instance_name
        self.input_names = tuple(input_names)
        self.output_names = tuple(output_names)
        self._in = inputs
        self._out = outputs
        self._time = float(start_time)
        self._origin = float(start_time)  # step ends lie on origin + k h (see step)
        self._stop_time = inf if stop_time is None else float(stop_time)
        self._input_count = len(self.input_names)
        # what every step touches, one attribute away
        self._in_identity, self._in_values = inputs.identity, inputs.block.values
        self._out_identity, self._out_view = outputs.identity, outputs.block.view
        self._out_block, self._out_doubles = outputs.block, _doubles(outputs.block)
        self._in_block, self._write_inputs = inputs.block, access.write_reals
        # states no output shows are scanned for non-finite values on their own
        states = _states(description)
        self._state_names = [repr(name) for _, name in states]
        self._unwatched_states = any(vr not in set(outputs.block.vrs) for vr, _ in states)
        self._state_doubles = memoryview(access.x).cast("B").cast("d")
        # what only some FMUs need goes around the stepper, off the common path
        advance = stepper.advance
        if self._unwatched_states:
            advance = self._checking_states(advance)
        if event_mode_inputs is not None:
            self._write_inputs = _write_nothing  # event_mode_inputs writes them all
            advance = _writing_first(event_mode_inputs, advance)
        self._advance = advance
        # where nothing goes between them, RK4 sets the inputs, advances and gets the outputs in one call
        self._whole_step: Callable[[float, float], None] | None = None
        if isinstance(stepper, Rk4Stepper) and not self._unwatched_states and event_mode_inputs is None:
            self._whole_step = stepper.step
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
            self._access.read_reals(self._out_block)
            self._check_finite(self._time)
        except FmuError as failure:
            self._fail(failure)
            raise
        return self._canonical_outputs()

    def step(self, t: float, h: float, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """Hold ``inputs`` (canonical order) over [t, t + h]; return the outputs at t + h.

        ``t`` must be the plant's time (to 1e-9 relative, absolute near 0): anything else is a
        programming error (ValueError). Where ``t`` is start_time + k h exactly (an agent's
        tick * step), the step ends at start_time + (k + 1) h, not at t + h, so that the FMU's
        communication points are the caller's tick times to the bit and a declared stop time
        N h is reached, not overshot by rounding. The returned array is a buffer the plant
        reuses on the next call: copy it to keep it.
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
        origin = self._origin
        k = round((t - origin) / h)
        t1 = origin + (k + 1) * h if origin + k * h == t else t + h
        if t1 > self._stop_time:
            t1 = self._to_stop_time(t1)
        whole_step = self._whole_step
        try:
            if whole_step is not None:
                whole_step(now, t1)
            else:
                self._write_inputs(self._in_block)
                self._advance(now, t1)
                self._access.read_reals(self._out_block)
            if not isfinite(sum(self._out_doubles)):
                self._check_outputs(t1)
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

    def _to_stop_time(self, t1: float) -> float:
        stop = self._stop_time
        if t1 - stop <= _TIME_TOLERANCE * max(1.0, abs(stop)):
            return stop  # a rounding past the stop time: the FMU may refuse any step beyond it
        raise ValueError(f"{self.path}: the step would end at t={t1!r}, past the stop time {stop!r}")

    def _bad_inputs(self, inputs: Sequence[float] | np.ndarray) -> None:
        raise ValueError(
            f"{self.path}: expected {self._input_count} inputs {self.input_names}, got {len(inputs)}"
        )

    def _check_finite(self, t: float) -> None:
        """Raise naming the first output, then state, that is not finite."""
        if not isfinite(sum(self._out_doubles)):
            self._check_outputs(t)
        if self._unwatched_states:
            self._check_states(t)

    def _check_outputs(self, t: float) -> None:
        """Raise naming the first output that is not finite (a sum of finite values may
        overflow too: then nothing is wrong)."""
        for name, value in zip(self._out.names, self._out_doubles):
            if not isfinite(value):
                self._non_finite(f"output {name}", value, t)

    def _check_states(self, t: float) -> None:
        """Raise naming the first state that is not finite, or an output first if one is."""
        self._access.read_states()
        if not isfinite(sum(self._state_doubles)):
            self._access.read_reals(self._out_block)
            self._check_outputs(t)
            for name, value in zip(self._state_names, self._state_doubles):
                if not isfinite(value):
                    self._non_finite(f"state {name}", value, t)

    def _checking_states(self, advance: Callable[[float, float], None]) -> Callable[[float, float], None]:
        def advance_and_check(t0: float, t1: float) -> None:
            advance(t0, t1)
            self._check_states(t1)

        return advance_and_check

    def _non_finite(self, what: str, value: float, t: float) -> None:
        raise FmuError(f"{self.path}: instance {self.instance_name}: {what} is {value!r} at t = {t!r} s")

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
    fmi_version: Literal[1, 2, 3] | None = None,
    solver: SolverSettings = SolverSettings(),
    parameters: Mapping[str, float] | None = None,
    start_values: Mapping[str, float] | None = None,
    start_time: float = 0.0,
    instance_name: str = "plant",
    stop_time: float | None = None,
) -> Plant:
    """Load, check and initialise an FMU as a plant with the given canonical ports.

    ``interface="auto"`` prefers model exchange. ``fmi_version`` None accepts the FMU's own
    version. ``parameters`` and ``start_values`` use the FMU's variable names. ``stop_time``
    None declares no stop time to the FMU; a given one is declared at initialisation, and no
    step goes past it. Every problem with the FMU or the request raises a one-line FmuError
    naming the file.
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
        access.initialize(start_time, values, stop_time)
        in_ports = _Ports(input_bindings, access.real_block(input_vrs), inputs)
        out_ports = _Ports(output_bindings, access.real_block(output_vrs), outputs)
        discrete = [description.variables[b.variable].variability == "discrete" for b in input_bindings]
        event_mode_inputs = None
        if description.kind == "me" and any(discrete):
            event_mode_inputs = _EventModeInputs(access, in_ports.block, discrete)
        stepper = _stepper(description, access, solver, start_time, in_ports.block, out_ports.block)
        if event_mode_inputs is not None:
            event_mode_inputs.stepper = stepper  # type: ignore[assignment]
        plant = Plant(
            description, access, stepper, inputs, outputs, in_ports, out_ports, start_time,
            instance_name, event_mode_inputs, stop_time,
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


def _states(description: FmuDescription) -> list[tuple[int | None, str]]:
    """(value reference, name) of each continuous state, in state order."""
    if description.kind != "me":
        return []
    states = [d.variable.derivative for d in description.model.derivatives]
    return [(None, f"number {i}") if v is None else (v.valueReference, v.name) for i, v in enumerate(states)]


def _stepper(
    description: FmuDescription, access: FmiAccess, solver: SolverSettings, start_time: float,
    inputs: RealBlock, outputs: RealBlock,
) -> Stepper:
    if description.kind == "cs":
        return CsStepper(access)
    next_time_event = event_iteration(access)  # the FMU leaves initialization in event mode
    if solver.method == "rk4":
        return Rk4Stepper(access, solver, next_time_event, inputs, outputs)
    return CvodeStepper(access, solver, start_time, next_time_event, inputs)
