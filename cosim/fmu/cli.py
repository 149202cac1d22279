"""`cosim fmu ...`: build the project's FMUs, and inspect or validate any FMU file."""

from __future__ import annotations

import argparse
import zipfile
from pathlib import Path

from cosim.errors import FmuError
from cosim.fmu.build import BUILTIN_MODELS, FMI_VERSIONS, build_fmu


def register(subparsers: argparse._SubParsersAction) -> None:
    fmu = subparsers.add_parser("fmu", help="build, inspect and validate FMUs")
    verbs = fmu.add_subparsers(dest="fmu_verb", required=True, metavar="ACTION")

    build = verbs.add_parser("build", help="compile the project's FMUs from fmus/ (cached unless --force)")
    build.add_argument("--model", default="all", choices=(*BUILTIN_MODELS, "all"), help="model to build (default: all)")
    build.add_argument("--fmi", default="all", choices=("2", "3", "all"), help="FMI version (default: all)")
    build.add_argument("--force", action="store_true", help="rebuild even if the cached FMU is up to date")
    build.set_defaults(handler=_build)

    inspect = verbs.add_parser("inspect", help="show an FMU's version, interfaces, platforms and variables")
    inspect.add_argument("file", type=Path, metavar="FILE.fmu")
    inspect.set_defaults(handler=_inspect)

    validate = verbs.add_parser("validate", help="check an FMU with fmpy's validation; non-zero exit on problems")
    validate.add_argument("file", type=Path, metavar="FILE.fmu")
    validate.set_defaults(handler=_validate)


def _build(args: argparse.Namespace) -> int:
    models = BUILTIN_MODELS if args.model == "all" else (args.model,)
    versions = FMI_VERSIONS if args.fmi == "all" else (int(args.fmi),)
    for model in models:
        for version in versions:
            print(build_fmu(model, version, force=args.force))
    return 0


def _read_model_description(file: Path):
    """fmpy's view of the file, or a one-line FmuError saying why there is none."""
    from fmpy import read_model_description  # lazy: 0.13 s of every other verb's start-up

    if not file.is_file():
        raise FmuError(f"{file}: no such file")
    if not zipfile.is_zipfile(file):
        raise FmuError(f"{file}: not an FMU (expected a zip archive containing modelDescription.xml)")
    try:
        return read_model_description(str(file), validate=False)
    except Exception as error:  # fmpy raises bare Exceptions for malformed archives and XML
        detail = " ".join(str(error).split())
        raise FmuError(f"{file}: cannot read modelDescription.xml ({detail})") from error


def _platforms(file: Path) -> list[str]:
    """The binaries/<platform> folders that hold a shared library."""
    with zipfile.ZipFile(file) as archive:
        parts = [name.split("/") for name in archive.namelist()]
    return sorted({p[1] for p in parts if len(p) == 3 and p[0] == "binaries" and p[2]})


def _inspect(args: argparse.Namespace) -> int:
    md = _read_model_description(args.file)
    interfaces = [
        name
        for name, present in (
            ("ModelExchange", md.modelExchange),
            ("CoSimulation", md.coSimulation),
            ("ScheduledExecution", getattr(md, "scheduledExecution", None)),
        )
        if present
    ]
    token = md.guid if md.fmiVersion.startswith("2") else md.instantiationToken
    print(f"file:          {args.file}")
    print(f"model:         {md.modelName}")
    print(f"FMI version:   {md.fmiVersion}")
    print(f"token:         {token}")
    print(f"interfaces:    {', '.join(interfaces) or '(none)'}")
    print(f"platforms:     {', '.join(_platforms(args.file)) or '(none)'}")
    print(f"states:        {md.numberOfContinuousStates}   event indicators: {md.numberOfEventIndicators}")
    rows = [("name", "vr", "type", "causality", "variability", "start", "unit")]
    for v in md.modelVariables:
        rows.append(
            (v.name, str(v.valueReference), v.type, v.causality or "", v.variability or "",
             "" if v.start is None else str(v.start), v.unit or "")
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    print("variables:")
    for row in rows:
        print("  " + "  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip())
    return 0


def _validate(args: argparse.Namespace) -> int:
    from fmpy.validation import validate_fmu  # lazy: 0.13 s of every other verb's start-up

    _read_model_description(args.file)  # a file that is no FMU at all is a user error, not a finding
    problems = validate_fmu(str(args.file))
    if not problems:
        print(f"{args.file}: no problems found")
        return 0
    print(f"{args.file}: {len(problems)} problem(s)")
    for problem in problems:
        print(f"  - {problem}")
    return 1
