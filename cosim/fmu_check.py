"""Every FMU a scenario names, opened once the way a run opens it, before anything runs.

`cosim check` calls `check_plants`: each vessel's plant is resolved, its FMU built first if it
is one of the project's own, then described, loaded, instantiated and initialised through
`cosim.assembly.open_vessel_plant` (ports, causality, types, interface, platform binary, FMI
version, parameters, start values, a binary that will not load, a GUID it refuses) and closed
again. Every vessel is tried, so all broken FMUs are named at once, one line each.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from agents.records import RecordLayout
from cosim.assembly import fmu_file, open_vessel_plant
from cosim.config.messages import display_path
from cosim.config.paths import build_path
from cosim.config.resolved import ResolvedFmu, resolve_fmu
from cosim.config.scenario import Scenario
from cosim.errors import CosimError
from cosim.fmu.builtin import builtin_fmu_is_current
from cosim.fmu.runnable import message
from cosim.plan import VesselPlan


@dataclass
class PlantCheck:
    """What opening every vessel's plant found."""

    built: list[str] = field(default_factory=list)  # one line per builtin FMU: built or up to date
    opened: dict[str, list[str]] = field(default_factory=dict)  # what was opened -> vessel ids
    problems: list[str] = field(default_factory=list)  # one line per vessel that cannot run


def _build(fmu: ResolvedFmu) -> str:
    """Build (or find up to date) one of the project's FMUs as a run would; the line saying which."""
    model, version = fmu.builtin_model or "", fmu.fmi_version or 2
    fresh = builtin_fmu_is_current(model, version, fmu.interface)
    built = fmu_file(fmu)
    state = "up to date" if fresh else "built"
    return f"building builtin:{model} (FMI {version}) from fmus/{model}: {display_path(str(built))} ({state})"


def _label(fmu: ResolvedFmu, fmi_version: int, interface: str) -> str:
    where = fmu.path if fmu.builtin_model else display_path(fmu.path)
    how = f"model exchange by {fmu.solver.method}" if interface == "me" else "co-simulation"
    return f"{where} (FMI {fmi_version}, {how})"


def check_plants(scenario: Scenario) -> PlantCheck:
    """Open and close every vessel's plant; collect what was built, opened and refused."""
    check = PlantCheck()
    build_failures: dict[tuple[str, int, str], str] = {}  # each builtin FMU built once: its error or ""
    for index, vessel in enumerate(scenario.vessels):
        fmu = resolve_fmu(vessel.fmu, scenario.current.u_c, scenario.current.v_c)
        model = fmu.builtin_model
        if model is not None:
            key = (model, fmu.fmi_version or 2, fmu.interface)
            if key not in build_failures:
                try:
                    check.built.append(_build(fmu))
                    build_failures[key] = ""
                except CosimError as error:
                    build_failures[key] = message(error)
            if build_failures[key]:
                check.problems.append(f"vessel {vessel.id}: {build_failures[key]}")
                continue
        # the plant as a run opens it: the plan's other parts play no part in opening it
        stand_in = VesselPlan(
            index=index, id=vessel.id, fmu=fmu, initial=vessel.initial.values(), path=build_path(vessel.path),
            neighbours=(), controller=None, layout=RecordLayout({}),
        )
        try:
            plant = open_vessel_plant(stand_in)
        except CosimError as error:
            check.problems.append(f"vessel {vessel.id}: {message(error)}")
            continue
        try:
            check.opened.setdefault(_label(fmu, plant.fmi_version, plant.interface), []).append(vessel.id)
        finally:
            plant.close()
    return check
