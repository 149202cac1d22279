"""Two hulls from two toolchains in one formation: the paper's C vessel and the Otter USV (a
pythonfmu FMU in NED, degrees and positions only), all under the paper's law, each with its own
nominal model. The run is bit-identical in process and over Zenoh, and the cooperation holds
despite the Otters' model mismatch."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.config.loading import load_scenario
from cosim.controllers.measures import time_to_converge
from cosim.log.reader import load_run
from cosim.plan import make_plan
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO

MIXED = PAPER_SCENARIO.parent / "mixed_fleet.yaml"


def test_each_hull_gets_its_own_plant_and_nominal_model() -> None:
    plan = make_plan(load_scenario(MIXED))
    kinds = {v.id: (v.fmu.builtin_model, v.controller.model.m_u, v.controller.K2) for v in plan.vessels}
    assert kinds == {
        "v1": ("vessel3dof", 421.8, (200.0, 200.0, 200.0)),
        "o1": ("otter", 85.5, (300.0, 600.0, 600.0)),
        "v2": ("vessel3dof", 421.8, (200.0, 200.0, 200.0)),
        "o2": ("otter", 85.5, (300.0, 600.0, 600.0)),
    }
    # the Otter names no damping parameters of the law's regressor: no truth to score against
    assert plan.vessels[1].controller.truth is None and plan.vessels[0].controller.truth is not None


def test_mixed_fleet_runs_in_process_and_over_zenoh_bit_identically(tmp_path: Path) -> None:
    logs = {}
    for transport in ("inprocess", "zenoh"):
        scenario = load_scenario(MIXED, ["time.duration=15", f"transport.kind={transport}"])
        run_scenario(scenario, run_id=f"mixed-{transport}", log_path=tmp_path / f"{transport}.mcap", figures=False)
        logs[transport] = load_run(tmp_path / f"{transport}.mcap")
    local, remote = logs["inprocess"], logs["zenoh"]
    assert local.vessel_ids == remote.vessel_ids == ["v1", "o1", "v2", "o2"]
    for vessel_id, fields in local.vessels.items():
        for name, values in fields.items():
            assert values.tobytes() == remote.vessels[vessel_id][name].tobytes(), (vessel_id, name)
    for name, values in local.fleet.items():
        assert values.tobytes() == remote.fleet[name].tobytes(), name


def test_the_formation_holds_with_the_otters_model_mismatch(tmp_path: Path) -> None:
    result = run_scenario(load_scenario(MIXED), run_id="mixed", log_path=tmp_path / "mixed.mcap", figures=False)
    log, late = result.log, result.log.t >= 400.0
    z1 = {v: np.linalg.norm(log.vessels[v]["z1"], axis=1) for v in log.vessel_ids}
    # the paper's hulls, whose plant is the law's model, end on their paths ...
    assert z1["v1"][late].max() < 0.5 and z1["v2"][late].max() < 0.5
    # ... the Otters within 1.5 m: the Munk moment and linear sway damping the law cannot model
    assert 0.5 < z1["o1"][late].max() < 1.5 and 0.5 < z1["o2"][late].max() < 1.5
    # and the four stay in formation
    theta = np.linalg.norm(log.fleet["theta"], axis=1)
    assert theta[late].max() < 0.1
    assert time_to_converge(log.t, theta < 0.1) < 250.0
