"""Per-vessel controller settings: a vessel's (or fleet_defaults') `controller:` mapping laid over
the scenario's controller section, validated by the same type, errors located at the vessel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from agents.cpf.model import NominalModel
from cosim.config.loading import load_scenario
from cosim.log.reader import load_run
from cosim.plan import make_plan
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO
from scenario_files import THREE_VESSELS, error_of, in_tmp, write  # noqa: F401 - in_tmp is an autouse fixture

MIXED_FLEET = """\
name: mixed
fleet_defaults:
  controller: {gains: {K1: 0.05}}
vessels:
  - {id: v1, path: {type: circle, radius: 30.0}}
  - id: big
    path: {type: circle, radius: 40.0}
    controller:
      model: {m_u: 2000.0, m_v: 4000.0, I_r: 3000.0, X_u: -2.0, N_r: -1.0}
      gains: {K2: [300, 400, 500], E: 0.2}
  - id: v3
    path: {type: circle, radius: 50.0}
    controller: null               # drops fleet_defaults' controller mapping: the section as is
controller:
  gains: {K2: 150.0, E: [0.1, 0.3, 0.5]}
"""






def test_vessel_model_and_gains_reach_its_plan_and_only_its() -> None:
    scenario = load_scenario(write("mixed.yaml", MIXED_FLEET))
    v1, big, v3 = (vessel.controller for vessel in make_plan(scenario).vessels)
    paper = NominalModel(421.8, 1008.1, 690.5, -0.5, -0.26)
    assert big.model == NominalModel(2000.0, 4000.0, 3000.0, -2.0, -1.0)
    assert v1.model == v3.model == paper
    assert big.K2 == (300.0, 400.0, 500.0)
    assert v1.K2 == v3.K2 == (150.0, 150.0, 150.0)  # the section's value
    assert v1.K1 == big.K1 == (0.05, 0.05, 0.05)  # fleet_defaults' mapping
    assert v3.K1 == (0.0375, 0.0375, 0.0375)  # null: the section (here the default) alone
    assert (v1.e, big.e, v3.e) == (0.1, 0.2, 0.5)  # the vessel's own E over the fleet's list
    assert (v1.v_L, big.v_L, v3.v_L) == (0.4, 0.4, 0.4)
    assert scenario.controller_of(1).gains.K2 == (300.0, 400.0, 500.0)
    assert scenario.controller_of(0).gains.E == (0.1, 0.3, 0.5)


def test_fleet_evaluator_weighs_each_vessel_with_its_own_e_and_d() -> None:
    text = THREE_VESSELS.replace(
        "radius: 50.0}}", "radius: 50.0}, controller: {gains: {E: 0.2, D: 0.05}}}"
    )
    plan = make_plan(load_scenario(write("x.yaml", text)))
    assert plan.fleet.e == (0.1, 0.1, 0.2) and plan.fleet.d == (0.01, 0.01, 0.05)
    assert [v.controller.e for v in plan.vessels] == [0.1, 0.1, 0.2]


def test_a_vessels_k2_is_the_one_its_law_applies(tmp_path: Path) -> None:
    """Tick 0 is the same state in both runs, so tau (eq. 14) differs by -(K2' - K2) z2 at v2 only."""
    base = ["time.duration=0.2"]
    logs = {}
    for label, extra in (("fleet", []), ("own", ["vessels.v2.controller.gains.K2=[150, 250, 120]"])):
        path = tmp_path / f"{label}.mcap"
        run_scenario(load_scenario(PAPER_SCENARIO, base + extra), run_id=label, log_path=path, figures=False)
        logs[label] = load_run(path).vessels
    fleet, own = logs["fleet"], logs["own"]
    for vessel_id in ("v1", "v3"):
        assert own[vessel_id]["tau"][0].tobytes() == fleet[vessel_id]["tau"][0].tobytes()
    z2 = fleet["v2"]["z2"][0]
    assert own["v2"]["z2"][0].tobytes() == z2.tobytes()
    expected = fleet["v2"]["tau"][0] - (np.array([150.0, 250.0, 120.0]) - 200.0) * z2
    assert np.allclose(own["v2"]["tau"][0], expected, rtol=1e-12, atol=1e-9)
    assert not np.allclose(own["v2"]["tau"][0], fleet["v2"]["tau"][0])


def test_los_gains_per_vessel() -> None:
    text = THREE_VESSELS + "controller: {type: los}\nfleet_defaults: {controller: {kp_u: 500.0}}\n"
    text = text.replace("radius: 40.0}}", "radius: 40.0}, controller: {type: los, kd_psi: 100.0}}")
    settings = [v.controller for v in make_plan(load_scenario(write("x.yaml", text))).vessels]
    assert [s.kp_u for s in settings] == [500.0, 500.0, 500.0]
    assert [s.kd_psi for s in settings] == [910.0, 100.0, 910.0]


# ---- bad input: one exact line each ---------------------------------------------------------


def test_unknown_key_in_a_vessels_controller_names_the_vessel() -> None:
    text = THREE_VESSELS.replace("radius: 40.0}}", "radius: 40.0}, controller: {gains: {K22: 150}}}")
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[1].controller.gains.K22: unknown key (did you mean 'K2'?)"
    )


def test_bad_value_in_a_vessels_controller() -> None:
    text = THREE_VESSELS.replace("radius: 50.0}}", "radius: 50.0}, controller: {model: {m_u: -3}}}")
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[2].controller.model.m_u: expected a number > 0, got -3"
    )


def test_bad_key_set_on_the_command_line_names_the_option() -> None:
    assert error_of("x.yaml", THREE_VESSELS, ("vessels.v2.controller.gains.Gama=[1, 1, 1, 1]",)) == (
        "x.yaml: --set vessels.v2.controller.gains.Gama=[1, 1, 1, 1]: "
        "vessels[1].controller.gains.Gama: unknown key (did you mean 'Gamma'?)"
    )


def test_bad_key_in_fleet_defaults_controller_is_named_there() -> None:
    text = THREE_VESSELS + "fleet_defaults: {controller: {modle: {m_u: 500.0}}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: fleet_defaults.controller.modle: unknown key (did you mean 'model'?)"
    )


def test_a_vessels_controller_type_must_be_the_fleets() -> None:
    text = THREE_VESSELS.replace("radius: 40.0}}", "radius: 40.0}, controller: {type: los, u_d: 0.5}}")
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[1].controller.type: expected 'cpf' (a vessel's controller is of the fleet's "
        "controller type), got 'los'"
    )


def test_fleet_wide_settings_and_per_vessel_lists_are_refused_on_a_vessel() -> None:
    text = THREE_VESSELS.replace("radius: 30.0}}", "radius: 30.0}, controller: {v_L: 0.5}}")
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[0].controller.v_L: the leader's reference speed, the same for every vessel "
        "(their xi all follow it): set controller.v_L instead"
    )
    text = THREE_VESSELS.replace("radius: 30.0}}", "radius: 30.0}, controller: {gains: {B: [1, 2, 3]}}}")
    assert error_of("y.yaml", text) == (
        "y.yaml: vessels[0].controller.gains.B: expected a positive number (this vessel's own b_i; a list "
        "of one per vessel belongs in controller.gains.B), got [1, 2, 3]"
    )


def test_a_vessels_controller_must_be_a_mapping() -> None:
    text = THREE_VESSELS.replace("radius: 30.0}}", "radius: 30.0}, controller: cpf}")
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[0].controller: expected a mapping of this vessel's own controller settings "
        "(laid over the controller section), got 'cpf'"
    )


def test_switching_the_fleets_type_leaves_vessel_keys_of_the_old_type_to_be_named() -> None:
    text = THREE_VESSELS.replace("radius: 40.0}}", "radius: 40.0}, controller: {gains: {E: 0.2}}}")
    assert error_of("x.yaml", text, ("controller.type=los",)) == (
        "x.yaml: vessels[1].controller.gains: unknown key (valid keys: type, u_d, delta, k_s, sigma_y, "
        "kp_u, ki_u, kd_u, kp_psi, ki_psi, kd_psi, tau_u_max, tau_r_max)"
    )


# ---- round trip ---------------------------------------------------------------------------------


def test_per_vessel_settings_round_trip_through_the_resolved_scenario() -> None:
    scenario = load_scenario(write("mixed.yaml", MIXED_FLEET), ["vessels.v1.controller.gains.B=2"])
    resolved = scenario.to_yaml()
    write("resolved.yaml", resolved)
    again = load_scenario("resolved.yaml")
    assert again == scenario
    assert [v.controller for v in make_plan(again).vessels] == [v.controller for v in make_plan(scenario).vessels]
    assert "K2: [300.0, 400.0, 500.0]" in resolved  # written as validated: floats


def test_without_per_vessel_settings_the_resolved_scenario_has_no_vessel_controller_key() -> None:
    data = yaml.safe_load(load_scenario(PAPER_SCENARIO).to_yaml())
    assert "controller" not in data["fleet_defaults"]
    assert all("controller" not in vessel for vessel in data["vessels"])
    assert data["controller"]["type"] == "cpf"
