"""Build the project's own FMUs from fmus/ with the machine's C compiler.

Each model is a `model.json` (its variable table: the single source of truth for names, value
references, start values, units) and a `model.c` (its equations). From the table this module
generates the C variable table the wrappers index and the modelDescription.xml of each FMI
version, so the binary and its description cannot disagree. The instantiation token (FMI 1 and
2 GUID) is a hash of everything that goes into a build, which also makes it the cache key:
`ensure_fmu` rebuilds exactly when the token stored in the cached FMU is not the current one.

An FMI 2 or 3 FMU holds every interface the model offers. FMI 1.0 has separate standards for
Model Exchange and Co-Simulation (other function names, other modelDescription.xml), so a
model becomes two FMI 1.0 FMUs, `<model>-fmi1me.fmu` and `<model>-fmi1cs.fmu`, from the same C
source; `interface` picks one.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import platform
import re
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal
from xml.etree import ElementTree as ET

from cosim.errors import FmuError
from cosim.locations import FMU_SOURCES, build_dir

# Every folder of fmus/ with a variable table is a model the builder can build.
BUILTIN_MODELS: tuple[str, ...] = tuple(
    sorted(entry.name for entry in FMU_SOURCES.iterdir() if (entry / "model.json").is_file())
)
FMI_VERSIONS: tuple[int, ...] = (1, 2, 3)
# FMI 1.0 FMUs are either Model Exchange or Co-Simulation; "auto" means Model Exchange there.
FMI1_INTERFACES: tuple[str, ...] = ("me", "cs")
Interface = Literal["auto", "me", "cs"]

COMMON_SOURCES = FMU_SOURCES / "common"
UNITS_FILE = COMMON_SOURCES / "units.json"
GENERATION_TOOL = "cosim.fmu.build"

# -std=c11 and -ffp-contract=off keep the arithmetic plain IEEE (no fused multiply-add), so
# results do not depend on the target's FMA support and match numpy step for step.
CFLAGS = ("-O2", "-shared", "-fPIC", "-std=c11", "-ffp-contract=off", "-fvisibility=hidden", "-Wall", "-Wextra")
LIBS = ("-lm",)

LOG_CATEGORIES = {
    "logEvents": "events: state and time events, event iteration",
    "logStatusWarning": "calls that return a warning",
    "logStatusError": "calls that return an error (always delivered, whatever loggingOn says)",
    "logAll": "every message",
}


# ---------------------------------------------------------------------------------------------
# The variable table


@dataclass(frozen=True)
class Variable:
    """One row of a model.json; `vr` is its 1-based position (FMI 3 reserves 0 for time)."""

    name: str
    vr: int
    type: str  # "Real" or "Integer"
    causality: str
    variability: str
    initial: str | None
    start: float | int | None
    unit: str | None
    description: str
    is_state: bool
    derivative_of: str | None
    depends_on: tuple[str, ...] | None

    @property
    def c_name(self) -> str:
        """`der(u_r)` -> `der_u_r`: the identifier used in the generated C enums."""
        return "".join(c if c.isalnum() or c == "_" else "_" for c in self.name).strip("_")

    @property
    def effective_initial(self) -> str | None:
        """The FMI default for `initial` when model.json leaves it out."""
        if self.initial is not None:
            return self.initial
        if self.causality in ("parameter", "input"):
            return "exact"
        if self.causality in ("output", "local"):
            return "calculated"
        return None

    @property
    def computed(self) -> bool:
        """Produced by model_evaluate, so reading it may first need an evaluation."""
        return self.variability == "continuous" and self.effective_initial == "calculated"


@dataclass(frozen=True)
class ModelSpec:
    name: str
    description: str
    interfaces: tuple[str, ...]
    cs_max_step_parameter: str | None
    event_indicators: tuple[str, ...]
    variables: tuple[Variable, ...]

    def variable(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise FmuError(f"{self.source}: no variable named {name!r}")

    @property
    def source(self) -> Path:
        return FMU_SOURCES / self.name / "model.json"

    @property
    def states(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.is_state)

    @property
    def derivatives(self) -> tuple[Variable, ...]:
        """Derivatives in state order: FMI 2 and FMI 3 both take the state vector order from here."""
        by_state = {v.derivative_of: v for v in self.variables if v.derivative_of}
        return tuple(by_state[s.name] for s in self.states)

    @property
    def reals(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.type == "Real")

    @property
    def integers(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.type == "Integer")

    @property
    def has_cosimulation(self) -> bool:
        return "CoSimulation" in self.interfaces


def _check_model(model: str) -> None:
    if model not in BUILTIN_MODELS:
        raise FmuError(f"unknown FMU model {model!r}: expected one of {', '.join(BUILTIN_MODELS)}")


def _check_version(fmi_version: int) -> None:
    if fmi_version not in FMI_VERSIONS:
        raise FmuError(f"unsupported FMI version {fmi_version!r}: expected 1, 2 or 3")


def flavour(model: str, fmi_version: int, interface: Interface = "auto") -> str:
    """What one build produces, as named in its file: fmi2, fmi3, fmi1me or fmi1cs.

    For FMI 2 and 3 `interface` is not a choice (the FMU offers every interface of the model;
    the plant picks one when it opens the file); for FMI 1 it picks the standard, "auto" being
    Model Exchange, and the model must offer it."""
    _check_version(fmi_version)
    if interface not in ("auto", *FMI1_INTERFACES):
        raise FmuError(f"unknown FMU interface {interface!r}: expected 'me', 'cs' or 'auto'")
    if fmi_version != 1:
        return f"fmi{fmi_version}"
    kind = "me" if interface == "auto" else interface
    if kind == "cs" and not load_spec(model).has_cosimulation:
        raise FmuError(f"FMU model {model!r} has no CoSimulation interface, so no FMI 1.0 Co-Simulation FMU")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", model):
        raise FmuError(f"FMU model {model!r}: an FMI 1.0 modelIdentifier must be a C identifier")
    return f"fmi1{kind}"


def _units() -> dict[str, dict[str, int]]:
    table = json.loads(UNITS_FILE.read_text())
    return {name: exponents for name, exponents in table.items() if not name.startswith("_")}


def load_spec(model: str) -> ModelSpec:
    """Read and cross-check fmus/<model>/model.json."""
    _check_model(model)
    path = FMU_SOURCES / model / "model.json"
    try:
        raw = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise FmuError(f"{path}: cannot read the variable table ({error})") from error
    variables = []
    for index, row in enumerate(raw["variables"], start=1):
        is_derivative = "derivative_of" in row
        variables.append(
            Variable(
                name=row["name"],
                vr=index,
                type=row.get("type", "Real"),
                causality=row.get("causality", "local" if is_derivative else ""),
                variability=row.get("variability", "continuous" if is_derivative else ""),
                initial=row.get("initial"),
                start=row.get("start"),
                unit=row.get("unit"),
                description=row.get("description", ""),
                is_state=bool(row.get("state", False)),
                derivative_of=row.get("derivative_of"),
                depends_on=tuple(row["depends_on"]) if "depends_on" in row else None,
            )
        )
    spec = ModelSpec(
        name=model,
        description=raw.get("description", model),
        interfaces=tuple(raw["interfaces"]),
        cs_max_step_parameter=raw.get("cs_max_step_parameter"),
        event_indicators=tuple(raw.get("event_indicators", ())),
        variables=tuple(variables),
    )
    _validate_spec(spec)
    return spec


def _validate_spec(spec: ModelSpec) -> None:
    names = [v.name for v in spec.variables]
    if len(set(names)) != len(names):
        raise FmuError(f"{spec.source}: variable names are not unique")
    c_names = [v.c_name for v in spec.variables]
    if len(set(c_names)) != len(c_names):
        raise FmuError(f"{spec.source}: two variable names map to the same C identifier")
    units = _units()
    state_names = {s.name for s in spec.states}
    for v in spec.variables:
        if v.type not in ("Real", "Integer"):
            raise FmuError(f"{spec.source}: variable {v.name!r} has type {v.type!r}, expected Real or Integer")
        if v.unit is not None and v.unit not in units:
            raise FmuError(f"{spec.source}: unit {v.unit!r} of {v.name!r} is missing from {UNITS_FILE}")
        if v.derivative_of is not None and v.derivative_of not in state_names:
            raise FmuError(f"{spec.source}: {v.name!r} is the derivative of {v.derivative_of!r}, which is not a state")
        for known in v.depends_on or ():
            spec.variable(known)
    derivative_of = [v.derivative_of for v in spec.variables if v.derivative_of]
    if sorted(derivative_of) != sorted(state_names):
        raise FmuError(f"{spec.source}: every state needs exactly one derivative variable")
    for name in spec.event_indicators:
        spec.variable(name)
    if spec.has_cosimulation:
        if spec.cs_max_step_parameter is None:
            raise FmuError(f"{spec.source}: CoSimulation needs 'cs_max_step_parameter'")
        spec.variable(spec.cs_max_step_parameter)


# ---------------------------------------------------------------------------------------------
# Hashing: instantiation token and cache key


def _fmi_headers() -> Path:
    """The FMI headers fmpy ships; used in place, never copied into the repository."""
    import fmpy  # lazy: fmpy is 0.13 s of every scenario check, and only a build needs it

    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file():
        raise FmuError(f"the FMI headers are missing from fmpy's package ({headers})")
    return headers


def _hashed_files(model: str, fmi_version: int) -> list[Path]:
    headers = _fmi_headers()
    files = sorted(p for p in COMMON_SOURCES.rglob("*") if p.is_file())
    files += sorted(p for p in (FMU_SOURCES / model).rglob("*") if p.is_file())
    files += sorted(headers.glob(f"fmi{fmi_version}*.h"))
    files.append(Path(__file__).resolve())  # the generators live here
    return files


def source_digest(model: str, fmi_version: int, interface: Interface = "auto") -> str:
    """SHA-256 over every file that shapes the FMU, plus the compiler flags and the platform."""
    digest = hashlib.sha256()
    label = flavour(model, fmi_version, interface)
    digest.update(f"{model}\0{label}\0{platform_folder(fmi_version)}\0{' '.join(CFLAGS)}\0".encode())
    for path in _hashed_files(model, fmi_version):
        digest.update(path.name.encode() + b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def instantiation_token(model: str, fmi_version: int, interface: Interface = "auto") -> str:
    """The FMI 1/2 GUID / FMI 3 instantiationToken: the source digest spelled as a UUID."""
    return "{" + str(uuid.UUID(source_digest(model, fmi_version, interface)[:32])) + "}"


def platform_folder(fmi_version: int) -> str:
    """binaries/<folder> as fmpy looks it up on this machine (FMI 1 and 2 names, FMI 3 platform tuples)."""
    machine = platform.machine().lower()
    if machine in ("x86_64", "amd64"):
        arch = "x86_64"
    elif machine in ("aarch64", "arm64"):
        arch = "aarch64"
    else:
        raise FmuError(f"cannot build FMUs for machine type {platform.machine()!r}: expected x86_64 or aarch64")
    if not platform.system() == "Linux":
        raise FmuError(f"cannot build FMUs on {platform.system()}: only Linux is supported")
    return "linux64" if fmi_version in (1, 2) else f"{arch}-linux"


# ---------------------------------------------------------------------------------------------
# Generated C


def _c_double(value: float | int | None) -> str:
    """repr() round-trips exactly, so C and modelDescription.xml carry the same double."""
    return repr(float(value or 0.0))


def render_variables_header(spec: ModelSpec) -> str:
    reals, integers, states = spec.reals, spec.integers, spec.states
    lines = [
        f"/* Generated by {GENERATION_TOOL} from fmus/{spec.name}/model.json: do not edit. */",
        "#ifndef COSIM_MODEL_VARIABLES_H",
        "#define COSIM_MODEL_VARIABLES_H",
        f'#define MODEL_IDENTIFIER_STRING "{spec.name}"',
        f"#define MODEL_IDENTIFIER {spec.name}",
        f"#define MODEL_HAS_COSIMULATION {int(spec.has_cosimulation)}",
        f"#define N_VARIABLES {len(spec.variables)}",
        f"#define N_REALS {len(reals)}",
        f"#define N_INTEGERS {len(integers)}",
        f"#define N_INTEGERS_OR_1 {max(1, len(integers))}",
        f"#define N_STATES {len(states)}",
        f"#define N_STATES_OR_1 {max(1, len(states))}",
        f"#define N_EVENT_INDICATORS {len(spec.event_indicators)}",
        "/* Slots in ModelData.real / ModelData.integer. */",
        "enum { " + ", ".join(f"R_{v.c_name} = {i}" for i, v in enumerate(reals)) + " };",
    ]
    if integers:
        lines.append("enum { " + ", ".join(f"I_{v.c_name} = {i}" for i, v in enumerate(integers)) + " };")
    lines.append("/* Value references, as in modelDescription.xml. */")
    lines.append("enum { " + ", ".join(f"VR_{v.c_name} = {v.vr}" for v in spec.variables) + " };")
    if spec.has_cosimulation:
        parameter = spec.variable(spec.cs_max_step_parameter or "")
        lines.append(f"#define CS_MAX_STEP_SLOT R_{parameter.c_name}")
        lines.append(f"#define CS_MAX_STEP_VR VR_{parameter.c_name}")
    lines.append("#endif")
    return "\n".join(lines) + "\n"


def render_variables_source(spec: ModelSpec) -> str:
    rows = []
    for v in spec.variables:
        settable_before = v.causality in ("parameter", "input") or v.effective_initial in ("exact", "approx")
        prefix = "R_" if v.type == "Real" else "I_"
        rows.append(
            f'    {{"{v.name}", VR_{v.c_name}, TYPE_{v.type.upper()}, {prefix}{v.c_name}, '
            f'{"true" if settable_before else "false"}, {"true" if v.causality == "input" else "false"}, '
            f'{"true" if v.computed else "false"}, {_c_double(v.start)}}},'
        )
    state_slots = ", ".join(f"R_{s.c_name}" for s in spec.states) or "0"
    derivative_slots = ", ".join(f"R_{d.c_name}" for d in spec.derivatives) or "0"
    return "\n".join(
        [
            f"/* Generated by {GENERATION_TOOL} from fmus/{spec.name}/model.json: do not edit. */",
            '#include "model.h"',
            "",
            "const VariableInfo MODEL_VARIABLES[N_VARIABLES] = {",
            *rows,
            "};",
            f"const size_t MODEL_STATE_SLOTS[N_STATES_OR_1] = {{{state_slots}}};",
            f"const size_t MODEL_DERIVATIVE_SLOTS[N_STATES_OR_1] = {{{derivative_slots}}};",
            "",
        ]
    )


# ---------------------------------------------------------------------------------------------
# Generated modelDescription.xml


def _start_text(v: Variable) -> str:
    return str(int(v.start)) if v.type == "Integer" else repr(float(v.start))  # type: ignore[arg-type]


def _unit_definitions(spec: ModelSpec) -> ET.Element:
    table = _units()
    element = ET.Element("UnitDefinitions")
    for name in sorted({v.unit for v in spec.variables if v.unit} | {"s"}):
        unit = ET.SubElement(element, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in table[name].items()})
    return element


def _log_categories() -> ET.Element:
    element = ET.Element("LogCategories")
    for name, description in LOG_CATEGORIES.items():
        ET.SubElement(element, "Category", name=name, description=description)
    return element


def _common_attributes(v: Variable) -> dict[str, str]:
    attributes = {"name": v.name, "valueReference": str(v.vr)}
    if v.description:
        attributes["description"] = v.description
    attributes["causality"] = v.causality
    attributes["variability"] = v.variability
    if v.initial is not None:
        attributes["initial"] = v.initial
    return attributes


def _type_attributes(spec: ModelSpec, v: Variable, index_of: dict[str, str]) -> dict[str, str]:
    attributes: dict[str, str] = {}
    if v.effective_initial in ("exact", "approx"):
        attributes["start"] = _start_text(v)
    if v.derivative_of:
        attributes["derivative"] = index_of[v.derivative_of]
    if v.unit:
        attributes["unit"] = v.unit
    return attributes


def _dependencies(v: Variable, index_of: dict[str, str]) -> dict[str, str]:
    if v.depends_on is None:
        return {}
    return {"dependencies": " ".join(index_of[name] for name in v.depends_on)}


def _initial_unknowns(spec: ModelSpec) -> list[Variable]:
    """Outputs and state derivatives calculated during initialization, in value-reference order."""
    unknowns = {v.name: v for v in spec.variables if v.causality == "output" and v.effective_initial == "calculated"}
    for state, derivative in zip(spec.states, spec.derivatives):
        for v in (state, derivative):
            if v.effective_initial in ("approx", "calculated"):
                unknowns[v.name] = v
    return sorted(unknowns.values(), key=lambda v: v.vr)


def _root(spec: ModelSpec, fmi_version: int, token: str) -> ET.Element:
    attributes = {"fmiVersion": "2.0" if fmi_version == 2 else "3.0", "modelName": spec.name}
    attributes["guid" if fmi_version == 2 else "instantiationToken"] = token
    attributes |= {
        "description": spec.description,
        "generationTool": GENERATION_TOOL,
        "variableNamingConvention": "structured",
    }
    if fmi_version == 2:
        attributes["numberOfEventIndicators"] = str(len(spec.event_indicators))
    return ET.Element("fmiModelDescription", attributes)


def _interfaces(spec: ModelSpec, fmi_version: int, root: ET.Element) -> None:
    state = "FMUstate" if fmi_version == 2 else "FMUState"
    snapshots = {f"canGetAndSet{state}": "true", f"canSerialize{state}": "true"}
    if fmi_version == 2:
        me = {"completedIntegratorStepNotNeeded": "true"}
    else:
        me = {"needsCompletedIntegratorStep": "false"}
    ET.SubElement(root, "ModelExchange", {"modelIdentifier": spec.name} | me | snapshots)
    if spec.has_cosimulation:
        cs = {"canHandleVariableCommunicationStepSize": "true"}
        if fmi_version == 3:
            cs |= {"hasEventMode": "false"}
        ET.SubElement(root, "CoSimulation", {"modelIdentifier": spec.name} | cs | snapshots)


def render_model_description_fmi2(spec: ModelSpec, token: str) -> str:
    root = _root(spec, 2, token)
    _interfaces(spec, 2, root)
    root.append(_unit_definitions(spec))
    root.append(_log_categories())
    index_of = {v.name: str(position) for position, v in enumerate(spec.variables, start=1)}
    variables = ET.SubElement(root, "ModelVariables")
    for v in spec.variables:
        scalar = ET.SubElement(variables, "ScalarVariable", _common_attributes(v))
        ET.SubElement(scalar, v.type, _type_attributes(spec, v, index_of))
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    for v in spec.variables:
        if v.causality == "output":
            ET.SubElement(outputs, "Unknown", {"index": index_of[v.name]} | _dependencies(v, index_of))
    derivatives = ET.SubElement(structure, "Derivatives")
    for v in spec.derivatives:
        ET.SubElement(derivatives, "Unknown", {"index": index_of[v.name]} | _dependencies(v, index_of))
    initial = ET.SubElement(structure, "InitialUnknowns")
    for v in _initial_unknowns(spec):
        ET.SubElement(initial, "Unknown", index=index_of[v.name])
    return _serialise(root)


FMI3_TYPE = {"Real": "Float64", "Integer": "Int32"}


def render_model_description_fmi3(spec: ModelSpec, token: str) -> str:
    root = _root(spec, 3, token)
    _interfaces(spec, 3, root)
    root.append(_unit_definitions(spec))
    root.append(_log_categories())
    vr_of = {v.name: str(v.vr) for v in spec.variables}
    variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(
        variables,
        "Float64",
        name="time",
        valueReference="0",
        description="simulation time [s]",
        causality="independent",
        variability="continuous",
        unit="s",
    )
    for v in spec.variables:
        ET.SubElement(variables, FMI3_TYPE[v.type], _common_attributes(v) | _type_attributes(spec, v, vr_of))
    structure = ET.SubElement(root, "ModelStructure")
    for v in spec.variables:
        if v.causality == "output":
            ET.SubElement(structure, "Output", {"valueReference": vr_of[v.name]} | _dependencies(v, vr_of))
    for v in spec.derivatives:
        ET.SubElement(
            structure, "ContinuousStateDerivative", {"valueReference": vr_of[v.name]} | _dependencies(v, vr_of)
        )
    for v in _initial_unknowns(spec):
        ET.SubElement(structure, "InitialUnknown", valueReference=vr_of[v.name])
    for name in spec.event_indicators:
        ET.SubElement(structure, "EventIndicator", valueReference=vr_of[name])
    return _serialise(root)


# FMI 1.0 has no parameter causality and no local: parameters are internal variables of
# variability "parameter", locals are "internal".
_FMI1_CAUSALITY = {"input": "input", "output": "output", "local": "internal", "parameter": "internal"}


def _fmi1_variable(spec: ModelSpec, v: Variable, kind: str) -> ET.Element:
    attributes = {"name": v.name, "valueReference": str(v.vr)}
    if v.description:
        attributes["description"] = v.description
    attributes["variability"] = "parameter" if v.causality == "parameter" else v.variability
    attributes["causality"] = _FMI1_CAUSALITY[v.causality]
    element = ET.Element("ScalarVariable", attributes)
    typed: dict[str, str] = {}
    if v.effective_initial in ("exact", "approx"):
        # fixed: the start value is the initial value (exact), or only a guess (approx)
        typed |= {"start": _start_text(v), "fixed": "true" if v.effective_initial == "exact" else "false"}
    if v.unit:
        typed["unit"] = v.unit
    ET.SubElement(element, v.type, typed)
    inputs = {i.name for i in spec.variables if i.causality == "input"}
    if kind == "me" and v.causality == "output" and v.depends_on is not None:
        # Model Exchange: the inputs this output depends on directly (none listed means all)
        dependency = ET.SubElement(element, "DirectDependency")
        for name in v.depends_on:
            if name in inputs:
                ET.SubElement(dependency, "Name").text = name
    return element


def render_model_description_fmi1(spec: ModelSpec, token: str, kind: str) -> str:
    """modelDescription.xml of FMI for Model Exchange 1.0 (kind "me") or FMI for
    Co-Simulation 1.0 ("cs": the same, plus an Implementation element naming a stand-alone slave)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "1.0",
        "modelName": spec.name,
        "modelIdentifier": spec.name,
        "guid": token,
        "description": spec.description,
        "generationTool": GENERATION_TOOL,
        "variableNamingConvention": "structured",
        "numberOfContinuousStates": str(len(spec.states)),
        "numberOfEventIndicators": str(len(spec.event_indicators)),
    })
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted({v.unit for v in spec.variables if v.unit}):
        ET.SubElement(units, "BaseUnit", unit=name)
    variables = ET.SubElement(root, "ModelVariables")
    for v in spec.variables:
        variables.append(_fmi1_variable(spec, v, kind))
    if kind == "cs":
        implementation = ET.SubElement(root, "Implementation")
        standalone = ET.SubElement(implementation, "CoSimulation_StandAlone")
        ET.SubElement(standalone, "Capabilities", canHandleVariableCommunicationStepSize="true")
    return _serialise(root)


def _serialise(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def render_model_description(spec: ModelSpec, fmi_version: int, token: str, interface: Interface = "auto") -> str:
    label = flavour(spec.name, fmi_version, interface)
    if fmi_version == 1:
        return render_model_description_fmi1(spec, token, label.removeprefix("fmi1"))
    if fmi_version == 2:
        return render_model_description_fmi2(spec, token)
    return render_model_description_fmi3(spec, token)


# ---------------------------------------------------------------------------------------------
# Compiling and packaging


def _compiler() -> str:
    requested = os.environ.get("CC")
    candidates = [requested] if requested else ["cc", "gcc"]
    for candidate in candidates:
        found = shutil.which(candidate)
        if found:
            return found
    raise FmuError(f"no C compiler found (tried {', '.join(candidates)}): install gcc or set CC")


def _compile(spec: ModelSpec, fmi_version: int, token: str, work: Path, interface: Interface = "auto") -> Path:
    generated = work / "generated"
    generated.mkdir()
    (generated / "model_variables.h").write_text(render_variables_header(spec))
    (generated / "model_variables.c").write_text(render_variables_source(spec))
    library = work / f"{spec.name}.so"
    label = flavour(spec.name, fmi_version, interface)
    # FMI 1.0: one wrapper for both of its standards, the one compiled chosen by a macro
    wrapper_flags = [f"-DFMI1_COSIMULATION={int(label == 'fmi1cs')}"] if fmi_version == 1 else []
    sources = [
        COMMON_SOURCES / "instance.c",
        COMMON_SOURCES / f"fmi{fmi_version}.c",
        FMU_SOURCES / spec.name / "model.c",
        generated / "model_variables.c",
    ]
    command = [
        _compiler(),
        *CFLAGS,
        f"-I{_fmi_headers()}",
        f"-I{COMMON_SOURCES}",
        f"-I{generated}",
        f'-DINSTANTIATION_TOKEN="{token}"',
        *wrapper_flags,
        "-o",
        str(library),
        *map(str, sources),
        *LIBS,
    ]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    except OSError as error:
        raise FmuError(f"cannot run the C compiler {command[0]}: {error}") from error
    if result.returncode != 0:
        message = " | ".join(line.strip() for line in result.stderr.splitlines() if line.strip())
        what = f"FMI {fmi_version}" if fmi_version != 1 else f"FMI 1.0 {'CS' if label == 'fmi1cs' else 'ME'}"
        raise FmuError(f"compiling FMU {spec.name} ({what}) failed: {message[:4000]}")
    return library


def _package(spec: ModelSpec, fmi_version: int, token: str, library: Path, fmu: Path, interface: Interface = "auto") -> None:
    with zipfile.ZipFile(fmu, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", render_model_description(spec, fmi_version, token, interface))
        archive.write(library, f"binaries/{platform_folder(fmi_version)}/{spec.name}.so")


def token_of(fmu: Path) -> str | None:
    """The GUID / instantiationToken recorded in an FMU, or None if it is missing or unreadable."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            root = ET.fromstring(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return None
    return root.get("guid") or root.get("instantiationToken")


@contextlib.contextmanager
def exclusive_build(target: Path) -> Iterator[None]:
    """Serialises builds of one FMU across processes; readers never see a half-written file
    because the finished archive is moved into place with os.replace."""
    lock_path = target.with_name(target.name + ".lock")
    with open(lock_path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def fmu_path(model: str, fmi_version: int, out_dir: Path | None = None, interface: Interface = "auto") -> Path:
    """<out_dir>/<model>-fmi2.fmu, -fmi3.fmu, -fmi1me.fmu or -fmi1cs.fmu."""
    return (out_dir or build_dir() / "fmus") / f"{model}-{flavour(model, fmi_version, interface)}.fmu"


def build_fmu(
    model: str, fmi_version: int, out_dir: Path | None = None, force: bool = False, interface: Interface = "auto"
) -> Path:
    """Build fmus/<model> as an FMI `fmi_version` FMU; skipped when an up-to-date one exists, unless `force`.

    `interface` matters for FMI 1 only ("me" or "cs"; "auto" is "me"), see `flavour`."""
    _check_model(model)
    label = flavour(model, fmi_version, interface)
    spec = load_spec(model)
    target = fmu_path(model, fmi_version, out_dir, interface)
    target.parent.mkdir(parents=True, exist_ok=True)
    token = instantiation_token(model, fmi_version, interface)
    with exclusive_build(target):
        if not force and token_of(target) == token:
            return target
        with tempfile.TemporaryDirectory(prefix=f".{model}-{label}-", dir=target.parent) as scratch:
            work = Path(scratch)
            library = _compile(spec, fmi_version, token, work, interface)
            staged = work / target.name
            _package(spec, fmi_version, token, library, staged, interface)
            os.replace(staged, target)
    return target


def ensure_fmu(model: str, fmi_version: int, interface: Interface = "auto") -> Path:
    """The cached FMU under build_dir()/fmus, rebuilt first if the sources changed since it was built.

    `interface` matters for FMI 1 only: ``ensure_fmu("vessel3dof", 1, interface="cs")`` is the
    FMI 1.0 Co-Simulation FMU, "me" (or "auto") the Model Exchange one."""
    return build_fmu(model, fmi_version, interface=interface)
