"""The second controller type plugs in end to end: the LOS baseline scenario runs in process and
over Zenoh bit for bit, and shows what the paper's cooperation adds on the same water."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.config.loading import load_scenario
from cosim.errors import ConfigError
from cosim.log.reader import load_run
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO

LOS_SCENARIO = PAPER_SCENARIO.parent / "los_baseline.yaml"
SAME_WATER = ["current.speed=0.2", "current.direction_deg=-45"]


def test_los_runs_in_process_and_over_zenoh_bit_identically(tmp_path: Path) -> None:
    logs = {}
    for transport in ("inprocess", "zenoh"):
        scenario = load_scenario(LOS_SCENARIO, ["time.duration=20", f"transport.kind={transport}"])
        run_scenario(scenario, run_id=f"los-{transport}", log_path=tmp_path / f"{transport}.mcap", figures=False)
        logs[transport] = load_run(tmp_path / f"{transport}.mcap")
    local, remote = logs["inprocess"], logs["zenoh"]
    assert list(local.vessels) == list(remote.vessels) == ["v1", "v2", "v3"]
    assert local.edges == {} and remote.edges == {}  # nothing crosses the graph
    for vessel_id, fields in local.vessels.items():
        assert set(fields) >= {"e_cross", "s_along", "chi_d", "psi_err", "u_err", "xi", "tau"}
        for name, values in fields.items():
            assert values.tobytes() == remote.vessels[vessel_id][name].tobytes(), (vessel_id, name)
    assert local.fleet["xi_spread"].tobytes() == remote.fleet["xi_spread"].tobytes()


def test_without_cooperation_the_formation_drifts_apart_where_the_paper_law_holds_it(tmp_path: Path) -> None:
    alone = run_scenario(load_scenario(LOS_SCENARIO), run_id="alone", log_path=tmp_path / "los.mcap", figures=False)
    together = run_scenario(
        load_scenario(PAPER_SCENARIO, SAME_WATER), run_id="together", log_path=tmp_path / "cpf.mcap", figures=False
    )
    # each LOS vessel is on its path at its speed ...
    assert alone.metrics["cross_track_final_max"] < 0.5
    assert not np.isnan(alone.metrics["time_to_converge"])
    # ... but nothing keeps them on one radius: tens of metres apart along the formation
    assert alone.metrics["xi_spread_final"] > 20.0
    # the cooperative law on the same water ends on one radius
    assert together.metrics["theta_final"] < 0.05
    assert together.metrics["z1_final_max"] < 0.5


def test_switching_the_controller_type_replaces_the_section() -> None:
    """`controller.type=los` on a CPF scenario drops the CPF keys instead of rejecting them."""
    scenario = load_scenario(PAPER_SCENARIO, ["controller.type=los"])
    assert scenario.controller.type == "los" and scenario.controller.u_d == 0.4
    with pytest.raises(ConfigError) as error:
        load_scenario(LOS_SCENARIO, ["controller.gains.K2=150"])
    assert str(error.value).startswith(f"{LOS_SCENARIO}: --set controller.gains.K2=150: controller.gains: unknown key")
