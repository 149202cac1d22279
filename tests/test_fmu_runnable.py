"""FMUs the project cannot run are named before anything runs: `cosim fmu validate` says why
after fmpy's own checks, and `cosim check` opens every FMU a scenario names, one line per
broken vessel.

Broken FMUs are copies of the project's vessel FMU with one thing wrong in the archive.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.cli import main
from cosim.config.messages import display_path
from cosim.fmu.build import platform_folder

from fmu_archives import rewritten


def garbage_binary(source: Path, target: Path) -> Path:
    return rewritten(source, target, lambda n, c: b"\x7fELF?" if n.endswith(".so") else c)


def load_error(binary: str) -> str:
    """How a binary that will not load is named (fmpy's words, then the dynamic loader's)."""
    return rf"cannot load its binary: Failed to load shared library {re.escape(binary)}\. {re.escape(binary)}: [^\n]+"


def validated(capsys, path: Path) -> tuple[int, list[str]]:
    status = main(["fmu", "validate", str(path)])
    return status, capsys.readouterr().out.splitlines()


# ---- cosim fmu validate -------------------------------------------------------------------------


def test_validate_names_a_binary_that_will_not_load(vessel_fmu, fmi_version, tmp_path, capsys):
    path = garbage_binary(vessel_fmu, tmp_path / "garbage.fmu")
    status, lines = validated(capsys, path)
    assert status == 1
    assert lines[0] == f"{path}: 1 problem(s)"
    binary = f"binaries/{platform_folder(fmi_version)}/vessel3dof.so"
    assert re.fullmatch(rf"  - cosim cannot run it as ModelExchange or CoSimulation: {load_error(binary)}", lines[1])
    assert len(lines) == 2
    os.getcwd()  # the failed load left the working directory where it was


def test_validate_names_a_missing_platform_binary(vessel_fmu, fmi_version, tmp_path, capsys):
    folder = f"binaries/{platform_folder(fmi_version)}/"
    path = rewritten(vessel_fmu, tmp_path / "nobinary.fmu", lambda n, c: None if n.startswith(folder) else c)
    assert validated(capsys, path) == (1, [
        f"{path}: 1 problem(s)",
        "  - cosim cannot run it as ModelExchange or CoSimulation: no binary for this platform "
        f"(expected {folder}vessel3dof.so; the FMU has no binaries)",
    ])


def test_validate_names_a_guid_the_binary_refuses(vessel_fmu, fmi_version, tmp_path, capsys):
    wrong = "{00000000-0000-0000-0000-000000000000}"
    md = read_model_description(str(vessel_fmu))
    right = md.guid if fmi_version == 2 else md.instantiationToken
    attribute = "guid" if fmi_version == 2 else "instantiationToken"

    def edit(name: str, content: bytes) -> bytes:
        if name != "modelDescription.xml":
            return content
        old = f'{attribute}="{right}"'.encode()
        assert content.count(old) == 1
        return content.replace(old, f'{attribute}="{wrong}"'.encode())

    path = rewritten(vessel_fmu, tmp_path / "guid.fmu", edit)
    status, lines = validated(capsys, path)
    assert status == 1
    if fmi_version == 2:
        refusal = (f'fmi2Instantiate returned Error at t=0: fmi2Instantiate: GUID "{wrong}" does not match '
                   f'this FMU\'s GUID "{right}" (modelDescription.xml and binary differ)')
        assert lines == [f"{path}: 1 problem(s)", f"  - cosim cannot run it as ModelExchange or CoSimulation: {refusal}"]
    else:
        refusal = (f'returned Error at t=0: fmi3Instantiate: instantiationToken "{wrong}" does not match '
                   f'this FMU\'s token "{right}" (modelDescription.xml and binary differ)')
        assert lines == [
            f"{path}: 2 problem(s)",
            f"  - cosim cannot run it as ModelExchange: fmi3InstantiateModelExchange {refusal}",
            f"  - cosim cannot run it as CoSimulation: fmi3InstantiateCoSimulation {refusal}",
        ]


def test_validate_still_passes_the_project_fmus(vessel_fmu, ball_fmu, capsys):
    for path in (vessel_fmu, ball_fmu):
        assert validated(capsys, path) == (0, [f"{path}: no problems found"])


def test_validate_tries_only_the_interfaces_the_fmu_offers(ball_fmu, fmi_version, tmp_path, capsys):
    path = garbage_binary(ball_fmu, tmp_path / "ball.fmu")
    status, lines = validated(capsys, path)
    binary = f"binaries/{platform_folder(fmi_version)}/bouncing_ball.so"
    assert status == 1 and len(lines) == 2
    assert re.fullmatch(rf"  - cosim cannot run it as ModelExchange: {load_error(binary)}", lines[1])


# ---- cosim check --------------------------------------------------------------------------------


SCENARIO = """\
name: broken-fleet
graph: {topology: line}
vessels:
  - {id: v1, path: {type: circle, radius: 30.0}}
  - {id: v2, path: {type: circle, radius: 40.0}, fmu: {path: broken/v2.fmu}}
  - {id: v3, path: {type: circle, radius: 50.0}, fmu: {path: broken/v3.fmu}}
"""


@pytest.fixture
def broken_fleet(tmp_path: Path) -> Path:
    """v1 the project's vessel (builtin), v2 a file that is no FMU, v3 a binary that will not load."""
    from cosim.fmu.build import ensure_fmu

    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "v2.fmu").write_bytes(b"PK? not really")
    garbage_binary(ensure_fmu("vessel3dof", 2), tmp_path / "broken" / "v3.fmu")
    scenario = tmp_path / "fleet.yaml"
    scenario.write_text(SCENARIO)
    return scenario


def test_check_names_every_broken_fmu_one_line_each(broken_fleet, capsys):
    assert main(["check", str(broken_fleet)]) == 2
    captured = capsys.readouterr()
    v2, v3 = broken_fleet.parent / "broken" / "v2.fmu", broken_fleet.parent / "broken" / "v3.fmu"
    first, second = captured.err.splitlines()
    assert first == f"cosim: error: vessel v2: {v2}: not an FMU (not a zip archive)"
    assert re.fullmatch(rf"cosim: error: vessel v3: {re.escape(str(v3))}: {load_error('binaries/linux64/vessel3dof.so')}",
                        second)
    assert re.fullmatch(r"building builtin:vessel3dof \(FMI 2\) from fmus/vessel3dof: \S+vessel3dof-fmi2\.fmu "
                        r"\((built|up to date)\)\n", captured.out)
    os.getcwd()  # the failed load left the working directory where it was


def test_check_without_fmus_checks_the_schema_alone(broken_fleet, capsys):
    assert main(["check", str(broken_fleet), "--no-fmu"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{broken_fleet}: scenario 'broken-fleet' is valid\n")
    assert out.endswith("  fmus       not opened (--no-fmu)\n")


def test_check_opens_good_fmus_and_says_so(broken_fleet, capsys):
    from cosim.fmu.build import ensure_fmu

    good = ensure_fmu("vessel3dof", 3)
    shown = display_path(str(good))  # relative to the working directory when inside it
    assert main(["check", str(broken_fleet), "--set", f"vessels.v2.fmu.path={good}", "--set", "vessels.v2.fmu.fmi_version=3",
                 "--set", f"vessels.v3.fmu.path={good}", "--set", "vessels.v3.fmu.fmi_version=null",
                 "--set", "vessels.v3.fmu.interface=cs"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-3:] == [
        "  fmus       v1: builtin:vessel3dof (FMI 2, model exchange by rk4) loaded and initialised",
        f"             v2: {shown} (FMI 3, model exchange by rk4) loaded and initialised",
        f"             v3: {shown} (FMI 3, co-simulation) loaded and initialised",
    ]


def test_check_resolved_keeps_its_output_yaml(broken_fleet, capsys):
    from cosim.config.loading import load_scenario

    assert main(["check", str(broken_fleet), "--set", "vessels.v2.fmu.path=builtin:vessel3dof",
                 "--set", "vessels.v3.fmu.path=builtin:vessel3dof", "--resolved"]) == 0
    captured = capsys.readouterr()
    resolved = broken_fleet.parent / "resolved.yaml"
    resolved.write_text(captured.out)
    assert load_scenario(resolved) == load_scenario(broken_fleet, ["vessels.v2.fmu.path=builtin:vessel3dof",
                                                                   "vessels.v3.fmu.path=builtin:vessel3dof"])
    assert captured.err.startswith("building builtin:vessel3dof (FMI 2)")
