"""`cosim fmu ...`: build the project's FMUs, and inspect or validate any FMU file."""

from __future__ import annotations

import argparse
import zipfile
from pathlib import Path

from cosim.errors import FmuError
from cosim.fmu.build import FMI1_INTERFACES, FMI_VERSIONS, build_fmu
from cosim.fmu.builtin import BUILTIN_FMUS
from cosim.fmu.python_models import PYTHON_MODELS, build_python_fmu


def register(subparsers: argparse._SubParsersAction) -> None:
    fmu = subparsers.add_parser("fmu", help="build, inspect and validate FMUs")
    verbs = fmu.add_subparsers(dest="fmu_verb", required=True, metavar="ACTION")

    build = verbs.add_parser("build", help="compile the project's FMUs from fmus/ (cached unless --force)")
    build.add_argument("--model", default="all", choices=(*BUILTIN_FMUS, "all"), help="model to build (default: all)")
    build.add_argument("--fmi", default="all", choices=("1", "2", "3", "all"),
                       help="FMI version of the C models (default: all; FMI 1 as both ME and CS FMUs)")
    build.add_argument("--force", action="store_true", help="rebuild even if the cached FMU is up to date")
    build.set_defaults(handler=_build)

    inspect = verbs.add_parser("inspect", help="show an FMU's version, interfaces, platforms and variables")
    inspect.add_argument("file", type=Path, metavar="FILE.fmu")
    inspect.set_defaults(handler=_inspect)

    validate = verbs.add_parser("validate", help="check an FMU with fmpy's validation; non-zero exit on problems")
    validate.add_argument("file", type=Path, metavar="FILE.fmu")
    validate.set_defaults(handler=_validate)

    _register_simulate(verbs)


def _build(args: argparse.Namespace) -> int:
    models = BUILTIN_FMUS if args.model == "all" else (args.model,)
    versions = FMI_VERSIONS if args.fmi == "all" else (int(args.fmi),)
    for model in models:
        if model in PYTHON_MODELS:  # one FMU: FMI 2.0 co-simulation, packaged by pythonfmu
            print(build_python_fmu(model, force=args.force))
            continue
        for version in versions:
            for interface in FMI1_INTERFACES if version == 1 else ("auto",):
                print(build_fmu(model, version, force=args.force, interface=interface))
    return 0


def _read_model_description(file: Path):
    """fmpy's view of the file, or a one-line FmuError saying why there is none."""
    from fmpy import read_model_description  # lazy: 0.13 s of every other verb's start-up

    from cosim.plant.description import check_value_references  # lazy: imports fmpy, as above

    if not file.is_file():
        raise FmuError(f"{file}: no such file")
    if not zipfile.is_zipfile(file):
        raise FmuError(f"{file}: not an FMU (expected a zip archive containing modelDescription.xml)")
    check_value_references(file)  # fmpy's reader would fail on int(None), naming nothing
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

    md = _read_model_description(args.file)  # a file that is no FMU at all is a user error, not a finding
    problems = validate_fmu(str(args.file))
    problems += _run_problems(args.file, md, problems)
    if not problems:
        print(f"{args.file}: no problems found")
        return 0
    print(f"{args.file}: {len(problems)} problem(s)")
    for problem in problems:
        print(f"  - {problem}")
    return 1


def _register_simulate(verbs: argparse._SubParsersAction) -> None:
    simulate = verbs.add_parser(
        "simulate",
        help="run one FMU alone through the plant layer and print or write its outputs",
        description="Run one FMU alone, as its plant runs in a scenario, with its own variable names: "
        "inputs and parameters held at their start values or at --set values, one row of time and every "
        "output variable per step (t = start included).",
    )
    simulate.add_argument("file", type=Path, metavar="FILE.fmu")
    simulate.add_argument("--stop", type=float, metavar="T",
                          help="stop time in s (default: the FMU's DefaultExperiment stopTime, else 1)")
    simulate.add_argument("--step", type=float, metavar="H",
                          help="output and macro step in s (default: the DefaultExperiment stepSize, else stop/500)")
    simulate.add_argument("--method", choices=("rk4", "cvode", "cs"),
                          help="rk4 or cvode: model exchange integrated here; cs: co-simulation doStep "
                          "(default: rk4 if the FMU has model exchange, else cs)")
    simulate.add_argument("--rtol", type=float, metavar="TOL",
                          help="CVode's relative tolerance (default: the DefaultExperiment tolerance, else 1e-8); "
                          "its absolute tolerance is 1/100 of it per unit of a state's nominal")
    simulate.add_argument("--set", dest="settings", action="append", default=[], metavar="NAME=VALUE",
                          help="a parameter, input or start value by the FMU's variable name (repeatable)")
    simulate.add_argument("--out", type=Path, metavar="FILE.csv",
                          help="write every row as CSV (default: print a short table)")
    simulate.set_defaults(handler=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    from cosim.fmu import simulate  # lazy: the plant layer and fmpy, 0.13 s of every other verb's start-up

    _read_model_description(args.file)  # a file that is no FMU at all says so as inspect and validate do
    result = simulate.simulate(
        args.file, stop=args.stop, step=args.step, method=args.method,
        settings=simulate.parse_settings(args.settings), rtol=args.rtol,
    )
    if args.out is None:
        print(simulate.table(result))
        return 0
    try:
        with open(args.out, "w", newline="") as out:
            simulate.write_csv(result, out)
    except OSError as error:
        raise FmuError(f"{args.out}: cannot write the results: {error.strerror or error}") from None
    print(f"{args.out}: {len(result.rows)} rows of {', '.join(result.columns)}")
    return 0


def _run_problems(file: Path, md, found: list) -> list[str]:
    """Why the project cannot run the FMU here, if it cannot: described, loaded and instantiated
    once through the plant layer for each interface it offers (what fmpy ``found`` not repeated)."""
    from cosim.fmu.runnable import run_problems  # lazy: the plant layer, only when an FMU is validated

    offered = [kind for kind, part in (("me", md.modelExchange), ("cs", md.coSimulation)) if part]
    return run_problems(file, offered, found)
