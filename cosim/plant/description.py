"""Checks on an FMU file before anything is loaded, so each mistake gets a one-line FmuError.

Reads the archive and its modelDescription.xml (through fmpy's parser; FMI 1.0, 2.0 and 3.x),
picks the interface (model exchange or co-simulation) the request needs, checks that the
platform binary is there and intact, and looks up the variables a plant will touch, checking
their causality, type and shape against what they will be used for.

fmpy reads FMI 1.0 in FMI 2 terms: an internal variable is "local", a parameter has causality
"parameter" and variability "fixed". An FMI 1.0 FMU is either model exchange or co-simulation.
"""

from __future__ import annotations

import difflib
import zipfile
import zlib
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
_REAL_TYPE = {1: "Real", 2: "Real", 3: "Float64"}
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

    def scalar(self, variable: ModelVariable, role: str) -> ModelVariable:
        """``variable`` itself, if it is a scalar: FMI 3 arrays are not supported."""
        if variable.dimensions:
            shape = "x".join(str(n) for n in variable.shape) or "unknown"
            raise self.fail(
                f"variable {variable.name!r} ({role}) is an array of shape {shape} (FMI 3 <Dimension>); "
                "array variables are not supported"
            )
        return variable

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
        return self.scalar(variable, role)

    def parameter(self, name: str) -> ModelVariable:
        variable = self.variable(name, "given as a parameter")
        if variable.causality != "parameter" or variable.variability not in ("fixed", "tunable"):
            raise self.fail(
                f"variable {name!r} is not a settable parameter (causality "
                f"{variable.causality!r}, variability {variable.variability!r})"
            )
        return self.scalar(variable, "given as a parameter")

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
            # FMI 1.0 has no `initial`: a variable without a start value takes none
            why = f"initial {variable.initial!r}" if variable.initial is not None else "no start value declared"
            raise self.fail(f"variable {name!r} takes no start value (causality {variable.causality!r}, {why})")
        return self.scalar(variable, "given a start value")


def describe(path: str | Path, interface: Interface = "auto", fmi_version: int | None = None) -> FmuDescription:
    """Check the FMU at ``path`` against the request and return its description."""
    path = Path(path)
    fmi_major, root = _check_archive(path)
    if fmi_version is not None and fmi_version != fmi_major:
        raise FmuError(f"{path}: is an FMI {fmi_major}.0 FMU but FMI {fmi_version} was requested")
    _check_value_references(path, root)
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
    if version == "1.0":
        return 1, root
    if version == "2.0":
        return 2, root
    if version is not None and version.startswith("3."):
        return 3, root
    raise FmuError(f"{path}: FMI version {version!r} is not supported (expected 1.0, 2.0 or 3.x)")


def missing_value_reference(root: etree._Element) -> str | None:
    """The problem with the first variable of a parsed modelDescription.xml that has no
    valueReference (fmpy's reader fails on it with a bare int(None)), or None."""
    variables = root.find("ModelVariables")
    for element in variables if variables is not None else ():
        name = element.get("name")  # fmpy skips what has no name (comments, stray elements) too
        if name is not None and element.get("valueReference") is None:
            return f"variable {name!r} has no valueReference (modelDescription.xml line {element.sourceline})"
    return None


def check_value_references(path: str | Path) -> None:
    """Raise a one-line FmuError if a variable of the FMU at ``path`` has no valueReference.
    An archive or XML that cannot be read is left to the caller's own reader to report."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            root = etree.fromstring(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, zlib.error, EOFError, etree.XMLSyntaxError):
        return
    _check_value_references(path, root)


def _check_value_references(path: Path, root: etree._Element) -> None:
    problem = missing_value_reference(root)
    if problem is not None:
        raise FmuError(f"{path}: {problem}")


def _needs_completed_step(root: etree._Element, fmi_major: int) -> bool:
    """FMI 1.0 always needs fmiCompletedIntegratorStep after an accepted step. FMI 2 says
    completedIntegratorStepNotNeeded (default false), FMI 3 the opposite,
    needsCompletedIntegratorStep (default false); fmpy reads neither for FMI 2, so read the XML."""
    if fmi_major == 1:
        return root.find("Implementation") is None  # model exchange (co-simulation: no integrator here)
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
    """The binary the modelIdentifier names is in the archive, for this platform, and intact."""
    platform = fmpy.platform if fmi_major in (1, 2) else fmpy.platform_tuple
    folder = f"binaries/{platform}/"
    expected = f"{folder}{model_identifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
        if expected in names:
            _check_member(path, archive, expected)
            return
    here = sorted(n[len(folder):] for n in names if n.startswith(folder) and n != folder)
    if here:  # a binary for this platform under another name: the modelIdentifier is wrong
        raise FmuError(
            f"{path}: the binary {expected} named by modelIdentifier {model_identifier!r} is missing "
            f"({folder.rstrip('/')} holds {', '.join(here)})"
        )
    platforms = sorted({parts[1] for parts in (n.split("/") for n in names) if len(parts) > 2 and parts[0] == "binaries"})
    has = ", ".join(platforms) if platforms else "no binaries"
    raise FmuError(f"{path}: no binary for this platform (expected {expected}; the FMU has {has})")


def _check_member(path: Path, archive: zipfile.ZipFile, name: str) -> None:
    """Read one member through, so that damaged data or a wrong CRC-32 is a one-line FmuError
    naming it (zipfile and zlib would say "Error -3 while decompressing data" and no more)."""
    try:
        with archive.open(name) as member:
            while member.read(1 << 20):
                pass
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as error:
        raise FmuError(f"{path}: the archive is corrupt: {name} {corruption(error)}") from None


def corruption(error: Exception) -> str:
    """What went wrong with a member, in words; the library's own text in parentheses."""
    if isinstance(error, zipfile.BadZipFile) and "CRC" in str(error):
        return "fails its CRC-32 check"
    if isinstance(error, NotImplementedError):
        return f"uses a compression this Python cannot read ({error})"
    if isinstance(error, EOFError):
        return "is truncated"
    return f"cannot be decompressed ({' '.join(str(error).split())})"
