"""Checks on an FMU file before anything is loaded, so each mistake gets a one-line FmuError.

Reads the archive and its modelDescription.xml (through fmpy's parser), picks the interface
(model exchange or co-simulation) the request needs, and looks up the variables a plant will
touch, checking their causality and type against what they will be used for.
"""

from __future__ import annotations

import difflib
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import fmpy
from fmpy.model_description import (
    CoSimulation,
    ModelDescription,
    ModelExchange,
    ModelVariable,
    ValidationError,
    read_model_description,
)
from lxml import etree

from cosim.errors import FmuError

Interface = Literal["auto", "me", "cs"]
Kind = Literal["me", "cs"]

_INTERFACE_NAMES = {"me": "ModelExchange", "cs": "CoSimulation"}
_REAL_TYPE = {2: "Real", 3: "Float64"}
# what a canonical port's variable may be: outputs may also be read from local variables
# (many FMUs keep their states local), inputs must be real inputs
_PORT_CAUSALITIES = {"input": ("input",), "output": ("output", "local")}
_START_CAUSALITIES = ("input", "output", "local")


@dataclass(frozen=True)
class FmuDescription:
    """What the plant needs to know about one FMU, checked against one request."""

    path: Path
    model: ModelDescription
    version: int
    kind: Kind
    interface: ModelExchange | CoSimulation
    variables: dict[str, ModelVariable]
    needs_completed_step: bool  # model exchange: must completedIntegratorStep follow each step?

    @property
    def model_identifier(self) -> str:
        return self.interface.modelIdentifier

    @property
    def state_count(self) -> int:
        return self.model.numberOfContinuousStates

    @property
    def event_indicator_count(self) -> int:
        return self.model.numberOfEventIndicators

    @property
    def real_type(self) -> str:
        return _REAL_TYPE[self.version]

    def fail(self, problem: str) -> FmuError:
        return FmuError(f"{self.path}: {problem}")

    def variable(self, name: str, role: str) -> ModelVariable:
        """The variable called ``name``; ``role`` says in the error what it was wanted for."""
        try:
            return self.variables[name]
        except KeyError:
            hint = difflib.get_close_matches(name, self.variables, n=1)
            maybe = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise self.fail(f"no variable named {name!r}{maybe}, {role}") from None

    def port_variable(self, canonical: str, fmu_name: str, direction: str) -> ModelVariable:
        """The real-valued variable carrying a canonical input or output port."""
        role = f"mapped from canonical {direction} {canonical!r}"
        variable = self.variable(fmu_name, role)
        allowed = _PORT_CAUSALITIES[direction]
        if variable.causality not in allowed:
            expected = " or ".join(repr(c) for c in allowed)
            raise self.fail(
                f"variable {fmu_name!r} ({role}) has causality {variable.causality!r}; "
                f"expected {expected}"
            )
        if variable.type != self.real_type:
            raise self.fail(
                f"variable {fmu_name!r} ({role}) is of type {variable.type}; "
                f"expected {self.real_type}"
            )
        return variable

    def parameter(self, name: str) -> ModelVariable:
        variable = self.variable(name, "given as a parameter")
        if variable.causality != "parameter" or variable.variability not in ("fixed", "tunable"):
            raise self.fail(
                f"variable {name!r} is not a settable parameter (causality "
                f"{variable.causality!r}, variability {variable.variability!r})"
            )
        return variable

    def start_variable(self, name: str) -> ModelVariable:
        variable = self.variable(name, "given a start value")
        if variable.causality == "parameter":
            raise self.fail(f"variable {name!r} is a parameter: set it under parameters")
        settable = (
            variable.causality in _START_CAUSALITIES
            and variable.variability != "constant"
            and variable.initial != "calculated"
            and variable.start is not None
        )
        if not settable:
            raise self.fail(
                f"variable {name!r} takes no start value (causality {variable.causality!r}, "
                f"initial {variable.initial!r})"
            )
        return variable


def describe(path: str | Path, interface: Interface = "auto", fmi_version: int | None = None) -> FmuDescription:
    """Check the FMU at ``path`` against the request and return its description."""
    path = Path(path)
    fmi_major, root = _check_archive(path)
    if fmi_version is not None and fmi_version != fmi_major:
        raise FmuError(f"{path}: is an FMI {fmi_major}.0 FMU but FMI {fmi_version} was requested")
    model = _read_model(path)
    kind = _choose_kind(path, model, interface)
    described = model.modelExchange if kind == "me" else model.coSimulation
    _check_binary(path, fmi_major, described.modelIdentifier)
    variables = {v.name: v for v in model.modelVariables}
    return FmuDescription(path, model, fmi_major, kind, described, variables, _needs_completed_step(root, fmi_major))


def _check_archive(path: Path) -> tuple[int, etree._Element]:
    """The FMU's major FMI version and its parsed XML, after checking the archive."""
    if not path.is_file():
        raise FmuError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"{path}: not an FMU (not a zip archive)")
    try:
        with zipfile.ZipFile(path) as archive:
            xml = archive.read("modelDescription.xml")
    except KeyError:
        raise FmuError(f"{path}: not an FMU (no modelDescription.xml in the archive)") from None
    except zipfile.BadZipFile as error:
        raise FmuError(f"{path}: not an FMU (a damaged zip archive: {error})") from None
    try:
        root = etree.fromstring(xml)
    except etree.XMLSyntaxError as error:
        raise FmuError(f"{path}: modelDescription.xml is not valid XML: {error.msg}") from None
    version = root.get("fmiVersion")
    if version == "2.0":
        return 2, root
    if version is not None and version.startswith("3."):
        return 3, root
    raise FmuError(f"{path}: FMI version {version!r} is not supported (expected 2.0 or 3.x)")


def _needs_completed_step(root: etree._Element, fmi_major: int) -> bool:
    """FMI 2 says completedIntegratorStepNotNeeded (default false), FMI 3 the opposite,
    needsCompletedIntegratorStep (default false); fmpy reads neither for FMI 2, so read the XML."""
    element = root.find("ModelExchange")
    if element is None:
        return False
    if fmi_major == 2:
        return element.get("completedIntegratorStepNotNeeded", "false") != "true"
    return element.get("needsCompletedIntegratorStep", "false") == "true"


def _read_model(path: Path) -> ModelDescription:
    try:
        return read_model_description(path, validate=True)
    except ValidationError as error:
        first = str(error.problems[0]).splitlines()[0] if error.problems else str(error)
        raise FmuError(f"{path}: modelDescription.xml breaks the FMI schema: {first}") from None
    except Exception as error:  # noqa: BLE001 - fmpy's reader fails in its own ways on what the schema allows
        raise FmuError(f"{path}: cannot read modelDescription.xml: {error}") from None


def _choose_kind(path: Path, model: ModelDescription, interface: Interface) -> Kind:
    offered = [kind for kind, part in (("me", model.modelExchange), ("cs", model.coSimulation)) if part]
    if interface == "auto":
        if not offered:
            raise FmuError(f"{path}: offers neither ModelExchange nor CoSimulation")
        return offered[0]
    if interface not in _INTERFACE_NAMES:
        raise FmuError(f"{path}: interface must be 'auto', 'me' or 'cs', not {interface!r}")
    if interface not in offered:
        has = " and ".join(_INTERFACE_NAMES[k] for k in offered) or "no usable interface"
        raise FmuError(f"{path}: has no {_INTERFACE_NAMES[interface]} interface (it has {has})")
    return interface


def _check_binary(path: Path, fmi_major: int, model_identifier: str) -> None:
    platform = fmpy.platform if fmi_major == 2 else fmpy.platform_tuple
    expected = f"binaries/{platform}/{model_identifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    if expected in names:
        return
    platforms = sorted({parts[1] for parts in (n.split("/") for n in names) if len(parts) > 2 and parts[0] == "binaries"})
    has = ", ".join(platforms) if platforms else "no binaries"
    raise FmuError(f"{path}: no binary for this platform (expected {expected}; the FMU has {has})")
