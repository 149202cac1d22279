"""A vessel FMU that speaks other names swaps in by configuration alone.

The test builds a "yard" variant of the project's vessel whose every port, state and current
parameter has another name (a copy of fmus/ with the variable table and the C identifiers
renamed), points a scenario at that file with a port map, and checks the run is the very same
run as with the project's own FMU.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import cosim.fmu.build as fmu_build
from cosim.config.loading import load_scenario
from cosim.errors import FmuError
from cosim.log.reader import load_run
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO

YARD_NAMES = {
    "tau_u": "Fx", "tau_v": "Fy", "tau_r": "Mz",
    "x": "north", "y": "east", "psi": "heading", "u_r": "surge", "v_r": "sway", "r": "yaw_rate",
    "u_c": "current_north", "v_c": "current_east",
}


def renamed(name: str) -> str:
    inner = re.fullmatch(r"der\((.+)\)", name)
    return f"der({YARD_NAMES.get(inner[1], inner[1])})" if inner else YARD_NAMES.get(name, name)


def c_identifier(name: str) -> str:
    return name.replace("der(", "der_").replace(")", "")


@pytest.fixture(scope="module")
def yard_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("yard")
    sources = folder / "fmus"
    shutil.copytree(fmu_build.FMU_SOURCES, sources)
    table_file = sources / "vessel3dof" / "model.json"
    table = json.loads(table_file.read_text())
    c_source = (sources / "vessel3dof" / "model.c").read_text()
    for row in table["variables"]:
        old, new = row["name"], renamed(row["name"])
        c_source = re.sub(rf"\bR_{re.escape(c_identifier(old))}\b", f"R_{c_identifier(new)}", c_source)
        row["name"] = new
        if "derivative_of" in row:
            row["derivative_of"] = renamed(row["derivative_of"])
        if "depends_on" in row:
            row["depends_on"] = [renamed(name) for name in row["depends_on"]]
    table_file.write_text(json.dumps(table, indent=1))
    (sources / "vessel3dof" / "model.c").write_text(c_source)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(fmu_build, "FMU_SOURCES", sources)
        patch.setattr(fmu_build, "COMMON_SOURCES", sources / "common")
        patch.setattr(fmu_build, "UNITS_FILE", sources / "common" / "units.json")
        return fmu_build.build_fmu("vessel3dof", 2, out_dir=folder / "build")


def yard_overrides(fmu: Path) -> list[str]:
    inputs = "{" + ", ".join(f"{p}: {YARD_NAMES[p]}" for p in ("tau_u", "tau_v", "tau_r")) + "}"
    outputs = "{" + ", ".join(f"{p}: {YARD_NAMES[p]}" for p in ("x", "y", "psi", "u_r", "v_r", "r")) + "}"
    return [
        f"fleet_defaults.fmu.path={fmu}",
        f"fleet_defaults.fmu.port_map.inputs={inputs}",
        f"fleet_defaults.fmu.port_map.outputs={outputs}",
        "fleet_defaults.fmu.current_parameters={u_c: current_north, v_c: current_east}",
        "fleet_defaults.fmu.parameters={}",
        "time.duration=30",
    ]


def test_a_renamed_vessel_fmu_gives_the_same_run_through_its_port_map(yard_fmu: Path, tmp_path: Path) -> None:
    own = tmp_path / "own.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO, ["time.duration=30"]), run_id="own", log_path=own, figures=False)
    yard = tmp_path / "yard.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO, yard_overrides(yard_fmu)), run_id="yard", log_path=yard, figures=False)
    reference, swapped = load_run(own), load_run(yard)
    for vessel_id, fields in reference.vessels.items():
        for name, values in fields.items():
            assert np.array_equal(swapped.vessels[vessel_id][name], values), (vessel_id, name)


def test_the_canonical_names_on_a_renamed_fmu_are_refused_by_name(yard_fmu: Path, tmp_path: Path) -> None:
    scenario = load_scenario(PAPER_SCENARIO, [f"fleet_defaults.fmu.path={yard_fmu}", "fleet_defaults.fmu.parameters={}",
                                              "fleet_defaults.fmu.current_parameters=null", "time.duration=1"])
    with pytest.raises(FmuError) as caught:
        run_scenario(scenario, run_id="unmapped", log_path=tmp_path / "unmapped.mcap", figures=False)
    assert str(caught.value) == f"{yard_fmu}: no variable named 'tau_u', mapped from canonical input 'tau_u'"
    assert not (tmp_path / "unmapped.mcap").exists()
