"""Thin access to one FMU instance (FMI 1.0, 2.0 or 3.0, model exchange or co-simulation).

fmpy's FMU1Model/FMU2Model/FMU3Model and FMU1Slave/FMU2Slave/FMU3Slave load the binary,
instantiate and set up; every FMI status is checked here and turned into an FmuError that
carries the FMU's own last log message. For the calls made many times per macro step this
module also exposes the raw ctypes function pointers (no argtypes, so no per-call conversion)
together with preallocated arguments: the integrators call them directly, or from C
(rk4_kernel.py) by their addresses.

FMI 1.0 is mapped onto the FMI 2 shape the integrators and events.py expect: its exported
names carry the modelIdentifier (``<id>_fmiGetReal``), it has no event or continuous-time
mode (entering them is nothing), fmiInitialize does the first event iteration itself (its
result is what the first update_discrete_states returns), and fmiEventUpdate iterates to
convergence. Its co-simulation calls are made raw: fmpy declares their result a string.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import weakref
import zipfile
import zlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_uint, c_uint8, c_void_p
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from fmpy.fmi1 import FMICallException, FMU1Model, FMU1Slave
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.model_description import ModelVariable

from cosim.errors import FmuError
from cosim.plant.description import FmuDescription, corruption
from cosim.plant.fmu_log import Fmi1Callbacks, Fmi2Callbacks, FmuLog, fmi3_logger, status_name

RawFunction = Callable[..., int]
_WARNING = 1

_FMI2_TYPE_SETTERS = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}
_FMI3_FLOATS = ("Float64", "Float32")
_FMI3_INTS = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")


class RealBlock:
    """Value references and a value buffer for one batch of real variables."""

    def __init__(self, value_references: Sequence[int]) -> None:
        n = len(value_references)
        self.vrs = (c_uint * n)(*value_references)
        self.values = (c_double * n)()
        self.n = c_size_t(n)
        # numpy view sharing the buffer: the FMU writes, the plant reads without a copy
        self.view = np.frombuffer(self.values, dtype=np.float64) if n else np.zeros(0)
        self.args: tuple = ()  # the raw set/get call's arguments, filled in by FmiAccess.real_block


@dataclass(frozen=True)
class MeRawCalls:
    """Raw model-exchange functions; each takes ``(instance, ...)`` and returns a status."""

    set_time: RawFunction  # (c, c_double)
    set_states: RawFunction  # (c, x, nx)
    get_states: RawFunction  # (c, x, nx)
    get_derivatives: RawFunction  # (c, dx, nx)
    get_event_indicators: RawFunction  # (c, z, nz)
    completed_step: RawFunction  # (c, no_set_prior, byref(enter), byref(terminate))
    names: dict[str, str]  # role -> the FMI function's name, for error messages


@dataclass(frozen=True)
class EventUpdate:
    """Result of one newDiscreteStates / updateDiscreteStates call."""

    needs_more: bool
    terminate: bool
    next_time: float | None  # states are re-read after every event, changed or not


def _frees_unsafely(description: FmuDescription) -> bool:
    """FMUs whose free call corrupts a Python host (see `FmiAccess.close`)."""
    return (description.model.generationTool or "").startswith("PythonFMU")


# Models of the instances this process left unfreed (see `FmiAccess.close`).
_UNFREED: list[str] = []


def unfreed_instances() -> tuple[str, ...]:
    """The models whose instances this process could not free: its interpreter's teardown is
    then unsafe (PythonFMU 0.7's library corrupts the heap as the process ends, and a native
    library's exit handler that allocates afterwards, Zenoh's for one, aborts the process)."""
    return tuple(_UNFREED)


class FmiAccess(ABC):
    """One instantiated FMU. Subclasses fill in what differs between FMI 2 and FMI 3."""

    version: int
    _classes: dict[str, type]
    _me_names: dict[str, str]
    set_real_name: str  # the FMI functions the ports are set and got with, named in errors
    get_real_name: str

    def __init__(self, description: FmuDescription, instance_name: str) -> None:
        self.description = description
        self.path = description.path
        self.kind = description.kind
        self.log = FmuLog(f"{description.path.name}:{instance_name}")
        self.failed = False
        self.time = c_double(0.0)  # the time last given to the FMU, named in error messages
        self.c = c_void_p()  # the instance, as a ctypes value so raw calls pass it unconverted
        self._instantiated = False
        self._unzipped = Path(tempfile.mkdtemp(prefix="cosim-fmu-"))
        # the unpacked files go with close(), or at the latest when this object is collected
        self._remove_files = weakref.finalize(self, shutil.rmtree, self._unzipped, ignore_errors=True)
        try:
            _extract(description.path, self._unzipped)
        except BaseException:
            self._remove_files()
            raise
        # fmpy changes into binaries/<platform> to load the library and does not change back
        # when loading fails; the folder is then deleted, and every later load in this process
        # would fail in a working directory that no longer exists
        cwd = os.getcwd()
        try:
            cls = self._classes[self.kind]
            self.fmu = cls(
                guid=description.model.guid,
                unzipDirectory=str(self._unzipped),
                modelIdentifier=description.model_identifier,
                instanceName=instance_name,
            )
        except Exception as error:  # noqa: BLE001 - ctypes and fmpy fail in many ways on a bad binary
            os.chdir(cwd)
            self._remove_files()
            # the unpacked copy is gone with this error: name the member inside the FMU instead
            detail = " ".join(str(error).split()).replace(f"{self._unzipped}{os.sep}", "")
            raise FmuError(f"{self.path}: cannot load its binary: {detail}") from None
        finally:
            os.chdir(cwd)
        dll = self.fmu.dll
        self.set_real_raw: RawFunction = dll[self._symbol(self.set_real_name)]
        self.get_real_raw: RawFunction = dll[self._symbol(self.get_real_name)]
        nx = description.state_count if self.kind == "me" else 0
        nz = description.event_indicator_count if self.kind == "me" else 0
        self.nx, self.nz = nx, nz
        self.x = (c_double * nx)()
        self.dx = (c_double * nx)()
        self.z = (c_double * nz)()
        self.nx_c = c_size_t(nx)
        self.nz_c = c_size_t(nz)
        if self.kind == "me":
            self.raw = MeRawCalls(**{role: dll[self._symbol(name)] for role, name in self._me_names.items()},
                                  names=dict(self._me_names))

    def _symbol(self, name: str) -> str:
        """The exported name of the FMI function ``name`` (FMI 1 prefixes the modelIdentifier)."""
        return name

    # -- status handling -------------------------------------------------------------

    def error(self, function: str, status: int) -> FmuError:
        """The error for ``function`` returning ``status``, with the FMU's last log message;
        marks the instance as failed (FMI then allows nothing but freeing it)."""
        self.failed = True
        message = self.log.last_message() or "(the FMU logged no message)"
        return FmuError(
            f"{self.path}: {function} returned {status_name(status)} at t={self.time.value:.9g}: {message}"
        )

    def check(self, status: int, function: str) -> None:
        """Raise on any status worse than Warning (Warnings are in the FMU's log already)."""
        if status > _WARNING:
            raise self.error(function, status)

    def _call(self, method: Callable[..., Any], *args: Any) -> Any:
        """Call an fmpy wrapper, turning its exception into our FmuError."""
        try:
            return method(*args)
        except FMICallException as failure:
            raise self.error(failure.function, failure.status) from None

    # -- real-valued batches (the ports), raw ------------------------------------------

    def real_block(self, value_references: Sequence[int]) -> RealBlock:
        """A batch of real variables to set or get together with one raw call."""
        block = RealBlock(value_references)
        block.args = self.real_args(block)
        return block

    @abstractmethod
    def real_args(self, block: RealBlock) -> tuple:
        """Arguments of the raw set/get real call for ``block``."""

    @abstractmethod
    def write_reals(self, block: RealBlock) -> None:
        """Give the FMU the block's values (one raw call)."""

    @abstractmethod
    def read_reals(self, block: RealBlock) -> None:
        """Fill the block's values from the FMU (one raw call)."""

    # -- set-up ----------------------------------------------------------------------

    @abstractmethod
    def initialize(
        self, start_time: float, values: Sequence[tuple[ModelVariable, float]], stop_time: float | None = None
    ) -> None:
        """Instantiate, set parameters and start values, and leave initialization mode.

        A stop time is declared to the FMU only if ``stop_time`` is given (stopTimeDefined
        false otherwise); the FMU may then refuse any step that ends past it."""

    def set_value(self, variable: ModelVariable, value: float) -> None:
        setter, converted = self._typed(self._scalar(variable), value)
        self._call(getattr(self.fmu, "set" + setter), [variable.valueReference], [converted])

    def get_value(self, variable: ModelVariable) -> float | int | bool:
        getter, _ = self._typed(self._scalar(variable), 0)
        return self._call(getattr(self.fmu, "get" + getter), [variable.valueReference])[0]

    def _scalar(self, variable: ModelVariable) -> ModelVariable:
        return self.description.scalar(variable, "read or set by name")

    @abstractmethod
    def _typed(self, variable: ModelVariable, value: float) -> tuple[str, float | int | bool]:
        """The fmpy accessor suffix for the variable's type, and ``value`` converted to it."""

    def _convert(self, variable: ModelVariable, value: float, kind: str) -> float | int | bool:
        if kind == "float":
            return float(value)
        if kind == "bool":
            if value not in (0, 1):
                raise FmuError(f"{self.path}: variable {variable.name!r} is Boolean; got {value!r}")
            return bool(value)
        if not float(value).is_integer():
            raise FmuError(f"{self.path}: variable {variable.name!r} is {variable.type}; got {value!r}")
        return int(value)

    # -- model exchange --------------------------------------------------------------

    def set_time(self, t: float) -> None:
        self.time.value = t
        self.check(self.raw.set_time(self.c, self.time), self.raw.names["set_time"])

    def write_states(self) -> None:
        self.check(self.raw.set_states(self.c, self.x, self.nx_c), self.raw.names["set_states"])

    def read_states(self) -> None:
        self.check(self.raw.get_states(self.c, self.x, self.nx_c), self.raw.names["get_states"])

    def read_derivatives(self) -> None:
        self.check(
            self.raw.get_derivatives(self.c, self.dx, self.nx_c), self.raw.names["get_derivatives"]
        )

    def read_event_indicators(self) -> None:
        if self.nz:
            self.check(
                self.raw.get_event_indicators(self.c, self.z, self.nz_c),
                self.raw.names["get_event_indicators"],
            )

    def completed_step(self) -> tuple[bool, bool]:
        """(enter event mode, terminate) after an accepted integrator step; skipped where the
        FMU declares it does not need the call."""
        if self.description.needs_completed_step:
            self.check(self.raw.completed_step(self.c, *self.completed_args), self.raw.names["completed_step"])
        return bool(self.enter_flag.value), bool(self.terminate_flag.value)

    def nominals(self, buffer: Any, n: int) -> None:
        self._call(self.fmu.getNominalsOfContinuousStates, buffer, n)

    def enter_event_mode(self) -> None:
        self._call(self.fmu.enterEventMode)

    @abstractmethod
    def update_discrete_states(self) -> EventUpdate:
        """One step of the event iteration (fmi2NewDiscreteStates / fmi3UpdateDiscreteStates)."""

    def enter_continuous_time_mode(self) -> None:
        self._call(self.fmu.enterContinuousTimeMode)

    # -- co-simulation ---------------------------------------------------------------

    @abstractmethod
    def do_step(self, t: float, h: float) -> None:
        """Advance a co-simulation FMU from ``t`` by ``h``."""

    # -- tear-down -------------------------------------------------------------------

    def close(self) -> None:
        """Terminate (unless the FMU failed), free the instance, unload, delete the files.

        A PythonFMU instance is terminated but never freed nor unloaded: its fmi2FreeInstance
        releases Python objects once too often when the host is itself a Python process, which
        corrupts the heap and crashes a later garbage collection (seen with PythonFMU 0.7). Its
        instance stays until the process ends.
        """
        try:
            if self._instantiated:
                self._instantiated = False
                try:
                    if not self.failed:
                        self._call(self.fmu.terminate)
                finally:
                    if _frees_unsafely(self.description):
                        _UNFREED.append(self.description.model.modelName)
                    else:
                        self.fmu.freeInstance()
        finally:
            self._release_callbacks()
            self._remove_files()

    def _release_callbacks(self) -> None:  # noqa: B027 - a hook; only FMI 3 has hooks to forget
        """Forget the logger hooks of this instance."""


class Fmi2Access(FmiAccess):
    version = 2
    _classes: ClassVar[dict[str, type]] = {"me": FMU2Model, "cs": FMU2Slave}
    _me_names: ClassVar[dict[str, str]] = {
        "set_time": "fmi2SetTime",
        "set_states": "fmi2SetContinuousStates",
        "get_states": "fmi2GetContinuousStates",
        "get_derivatives": "fmi2GetDerivatives",
        "get_event_indicators": "fmi2GetEventIndicators",
        "completed_step": "fmi2CompletedIntegratorStep",
    }
    set_real_name = "fmi2SetReal"
    get_real_name = "fmi2GetReal"

    def __init__(self, description: FmuDescription, instance_name: str) -> None:
        super().__init__(description, instance_name)
        self._callbacks = Fmi2Callbacks(self.log)
        self.no_set_prior = c_int(0)
        self.enter_flag = c_int(0)
        self.terminate_flag = c_int(0)
        self.completed_args = (self.no_set_prior, byref(self.enter_flag), byref(self.terminate_flag))
        self._do_step: RawFunction = self.fmu.dll["fmi2DoStep"]
        self._step_size = c_double(0.0)

    def real_args(self, block: RealBlock) -> tuple:
        return self.c, block.vrs, block.n, block.values

    def write_reals(self, block: RealBlock) -> None:
        status = self.set_real_raw(*block.args)
        if status:
            self.check(status, "fmi2SetReal")

    def read_reals(self, block: RealBlock) -> None:
        status = self.get_real_raw(*block.args)
        if status:
            self.check(status, "fmi2GetReal")

    def initialize(
        self, start_time: float, values: Sequence[tuple[ModelVariable, float]], stop_time: float | None = None
    ) -> None:
        self.time.value = start_time
        try:
            self.fmu.instantiate(callbacks=self._callbacks.struct)
        except FMICallException as failure:
            raise self.error(failure.function, failure.status) from None
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception when instantiate returns NULL
            raise self.error("fmi2Instantiate", 3) from None
        self._instantiated = True
        self.c.value = self.fmu.component
        self._call(self.fmu.setupExperiment, None, start_time, stop_time)
        for variable, value in values:
            self.set_value(variable, value)
        self._call(self.fmu.enterInitializationMode)
        self._call(self.fmu.exitInitializationMode)

    def _typed(self, variable: ModelVariable, value: float) -> tuple[str, float | int | bool]:
        setter = _FMI2_TYPE_SETTERS.get(variable.type)
        if setter is None:
            raise FmuError(f"{self.path}: variable {variable.name!r} is of type {variable.type}, not a number")
        kind = {"Real": "float", "Boolean": "bool"}.get(setter, "int")
        return setter, self._convert(variable, value, kind)


    def update_discrete_states(self) -> EventUpdate:
        needed, terminate, _, _, defined, next_time = self._call(self.fmu.newDiscreteStates)
        return EventUpdate(needed, terminate, next_time if defined else None)

    def do_step(self, t: float, h: float) -> None:
        self.time.value = t
        self._step_size.value = h
        status = self._do_step(self.c, self.time, self._step_size, self.no_set_prior)
        if status:
            self.check(status, "fmi2DoStep")

    def _release_callbacks(self) -> None:
        self._callbacks.release()


class Fmi3Access(FmiAccess):
    version = 3
    _classes: ClassVar[dict[str, type]] = {"me": FMU3Model, "cs": FMU3Slave}
    _me_names: ClassVar[dict[str, str]] = {
        "set_time": "fmi3SetTime",
        "set_states": "fmi3SetContinuousStates",
        "get_states": "fmi3GetContinuousStates",
        "get_derivatives": "fmi3GetContinuousStateDerivatives",
        "get_event_indicators": "fmi3GetEventIndicators",
        "completed_step": "fmi3CompletedIntegratorStep",
    }
    set_real_name = "fmi3SetFloat64"
    get_real_name = "fmi3GetFloat64"

    def __init__(self, description: FmuDescription, instance_name: str) -> None:
        super().__init__(description, instance_name)
        self.no_set_prior = c_bool(False)
        self.enter_flag = c_bool(False)
        self.terminate_flag = c_bool(False)
        self.completed_args = (self.no_set_prior, byref(self.enter_flag), byref(self.terminate_flag))
        self._do_step: RawFunction = self.fmu.dll["fmi3DoStep"]
        self._step_size = c_double(0.0)
        self._event_needed = c_bool(False)
        self._early_return = c_bool(False)
        self._last_time = c_double(0.0)
        self._step_outputs = (
            byref(self._event_needed), byref(self.terminate_flag),
            byref(self._early_return), byref(self._last_time),
        )

    def real_args(self, block: RealBlock) -> tuple:
        return self.c, block.vrs, block.n, block.values, block.n

    def write_reals(self, block: RealBlock) -> None:
        status = self.set_real_raw(*block.args)
        if status:
            self.check(status, "fmi3SetFloat64")

    def read_reals(self, block: RealBlock) -> None:
        status = self.get_real_raw(*block.args)
        if status:
            self.check(status, "fmi3GetFloat64")

    def initialize(
        self, start_time: float, values: Sequence[tuple[ModelVariable, float]], stop_time: float | None = None
    ) -> None:
        self.time.value = start_time
        try:
            self.fmu.instantiate(logMessage=fmi3_logger(self.log))
        except FMICallException as failure:
            raise self.error(failure.function, failure.status) from None
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception when instantiate returns NULL
            name = "fmi3InstantiateModelExchange" if self.kind == "me" else "fmi3InstantiateCoSimulation"
            raise self.error(name, 3) from None
        self._instantiated = True
        self.c.value = self.fmu.component
        for variable, value in values:
            self.set_value(variable, value)
        self._call(self.fmu.enterInitializationMode, None, start_time, stop_time)
        self._call(self.fmu.exitInitializationMode)

    def _typed(self, variable: ModelVariable, value: float) -> tuple[str, float | int | bool]:
        if variable.type in _FMI3_FLOATS:
            return variable.type, self._convert(variable, value, "float")
        if variable.type in _FMI3_INTS:
            return variable.type, self._convert(variable, value, "int")
        if variable.type == "Enumeration":
            return "Int64", self._convert(variable, value, "int")
        if variable.type == "Boolean":
            return "Boolean", self._convert(variable, value, "bool")
        raise FmuError(f"{self.path}: variable {variable.name!r} is of type {variable.type}, not a number")


    def update_discrete_states(self) -> EventUpdate:
        needed, terminate, _, _, defined, next_time = self._call(self.fmu.updateDiscreteStates)
        return EventUpdate(needed, terminate, next_time if defined else None)

    def do_step(self, t: float, h: float) -> None:
        self.time.value = t
        self._step_size.value = h
        status = self._do_step(self.c, self.time, self._step_size, self.no_set_prior, *self._step_outputs)
        if status:
            self.check(status, "fmi3DoStep")
        if self.terminate_flag.value:
            self.failed = True
            last = self.log.last_message() or "(the FMU logged no message)"
            raise FmuError(f"{self.path}: fmi3DoStep asked to terminate the simulation at t={t + h:.9g}: {last}")
        if self._early_return.value:
            raise FmuError(f"{self.path}: fmi3DoStep returned early at t={self._last_time.value:.9g}")


class Fmi1Access(FmiAccess):
    """FMI for Model Exchange 1.0 or FMI for Co-Simulation 1.0 (one FMU is one of them)."""

    version = 1
    _classes: ClassVar[dict[str, type]] = {"me": FMU1Model, "cs": FMU1Slave}
    # the names of the standard; the library exports them as <modelIdentifier>_<name>
    _me_names: ClassVar[dict[str, str]] = {
        "set_time": "fmiSetTime",
        "set_states": "fmiSetContinuousStates",
        "get_states": "fmiGetContinuousStates",
        "get_derivatives": "fmiGetDerivatives",
        "get_event_indicators": "fmiGetEventIndicators",
        "completed_step": "fmiCompletedIntegratorStep",
    }
    set_real_name = "fmiSetReal"
    get_real_name = "fmiGetReal"

    def __init__(self, description: FmuDescription, instance_name: str) -> None:
        super().__init__(description, instance_name)
        self._callbacks = Fmi1Callbacks(self.log)
        # fmiCompletedIntegratorStep(c, &callEventUpdate); FMI 1 has no terminate flag (stays 0)
        self.enter_flag = c_uint8(0)
        self.terminate_flag = c_uint8(0)
        self.completed_args = (byref(self.enter_flag),)
        self._pending_update: EventUpdate | None = None  # fmiInitialize's event iteration
        dll = self.fmu.dll
        if self.kind == "cs":
            self._initialize_slave: RawFunction = dll[self._symbol("fmiInitializeSlave")]
            self._do_step: RawFunction = dll[self._symbol("fmiDoStep")]
        self._step_size = c_double(0.0)
        self._new_step = c_uint8(1)  # fmiDoStep's newStep: this importer never repeats a step

    def _symbol(self, name: str) -> str:
        return f"{self.description.model_identifier}_{name}"

    def error(self, function: str, status: int) -> FmuError:
        # fmpy names the functions fmi1Xxx; the standard (and the library, after the prefix) fmiXxx
        return super().error("fmi" + function[4:] if function.startswith("fmi1") else function, status)

    def real_args(self, block: RealBlock) -> tuple:
        return self.c, block.vrs, block.n, block.values

    def write_reals(self, block: RealBlock) -> None:
        status = self.set_real_raw(*block.args)
        if status:
            self.check(status, "fmiSetReal")

    def read_reals(self, block: RealBlock) -> None:
        status = self.get_real_raw(*block.args)
        if status:
            self.check(status, "fmiGetReal")

    def initialize(
        self, start_time: float, values: Sequence[tuple[ModelVariable, float]], stop_time: float | None = None
    ) -> None:
        self.time.value = start_time
        name = "fmiInstantiateModel" if self.kind == "me" else "fmiInstantiateSlave"
        try:
            with self._callbacks.instantiating():
                self.fmu.instantiate(functions=self._callbacks.struct)
        except FMICallException as failure:
            raise self.error(failure.function, failure.status) from None
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception when fmiInstantiateModel returns NULL
            raise self.error(name, 3) from None
        if not self.fmu.component:  # fmpy does not check fmiInstantiateSlave's result
            raise self.error(name, 3)
        self._callbacks.bind(self.fmu.component)
        self._instantiated = True
        self.c.value = self.fmu.component
        if self.kind == "me":
            self.set_time(start_time)  # FMI 1.0 model exchange: the start time is set before fmiInitialize
        for variable, value in values:
            self.set_value(variable, value)
        if self.kind == "me":
            converged, _, _, terminate, upcoming, next_time = self._call(self.fmu.initialize)
            self._pending_update = EventUpdate(not converged, terminate, next_time if upcoming else None)
        else:
            defined = stop_time is not None
            status = self._initialize_slave(
                self.c, self.time, c_uint8(defined), c_double(stop_time if defined else 0.0)
            )
            self.check(status, "fmiInitializeSlave")

    def _typed(self, variable: ModelVariable, value: float) -> tuple[str, float | int | bool]:
        setter = _FMI2_TYPE_SETTERS.get(variable.type)
        if setter is None:
            raise FmuError(f"{self.path}: variable {variable.name!r} is of type {variable.type}, not a number")
        kind = {"Real": "float", "Boolean": "bool"}.get(setter, "int")
        return setter, self._convert(variable, value, kind)

    def nominals(self, buffer: Any, n: int) -> None:
        self._call(self.fmu.getNominalContinuousStates, buffer, n)

    def enter_event_mode(self) -> None:
        """FMI 1.0 has no event mode: fmiEventUpdate is called where the model is."""

    def update_discrete_states(self) -> EventUpdate:
        if self._pending_update is not None:  # the iteration fmiInitialize did at the start time
            update, self._pending_update = self._pending_update, None
            return update
        converged, _, _, terminate, upcoming, next_time = self._call(self.fmu.eventUpdate)
        return EventUpdate(not converged, terminate, next_time if upcoming else None)

    def enter_continuous_time_mode(self) -> None:
        """FMI 1.0 has no continuous-time mode to enter."""

    def do_step(self, t: float, h: float) -> None:
        self.time.value = t
        self._step_size.value = h
        status = self._do_step(self.c, self.time, self._step_size, self._new_step)
        if status:
            self.check(status, "fmiDoStep")

    def _release_callbacks(self) -> None:
        self._callbacks.release()


_ACCESS: dict[int, type[FmiAccess]] = {1: Fmi1Access, 2: Fmi2Access, 3: Fmi3Access}


def _extract(path: Path, target: Path) -> None:
    """Unpack the FMU member by member, so a damaged one is named (fmpy.extract would not)."""
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            name = info.filename
            if "\\" in name or ":" in name or name.startswith("/"):
                raise FmuError(f"{path}: the archive holds a path that is not a relative one with forward slashes: {name!r}")
            try:
                archive.extract(info, target)
            except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as error:
                raise FmuError(f"{path}: the archive is corrupt: {name} {corruption(error)}") from None


def open_access(description: FmuDescription, instance_name: str) -> FmiAccess:
    """Load the FMU's binary (not yet instantiated)."""
    return _ACCESS[description.version](description, instance_name)

