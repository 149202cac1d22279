"""Scenario files: exact messages for bad input, extends/overrides semantics, round trip."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import pytest

from agents.cpf.law import estimate_signs
from cosim.cli import main as cosim_main
from cosim.config.loading import load_scenario, scenario_from_mapping
from cosim.config.resolved import resolve_fmu
from cosim.errors import ConfigError
from cosim.locations import CONFIGS
from cosim.plan import make_plan

from scenario_files import THREE_VESSELS, error_of, in_tmp, write  # noqa: F401 - in_tmp is an autouse fixture

# ---- bad input: one exact line each ---------------------------------------------------------


def test_typo_in_a_key_suggests_the_valid_one() -> None:
    text = THREE_VESSELS.replace("{id: v2, path:", "{id: v2, pth:")
    assert error_of("x.yaml", text) == "x.yaml: vessels[1].pth: unknown key (did you mean 'path'?)"


def test_unknown_key_without_a_close_match_lists_the_valid_ones() -> None:
    text = THREE_VESSELS + "time: {length: 1}\n"
    assert error_of("x.yaml", text) == "x.yaml: time.length: unknown key (valid keys: step, duration, control_step)"


def test_wrong_type() -> None:
    text = THREE_VESSELS + "controller: {gains: {K2: abc}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: controller.gains.K2: expected a positive number or a list of 3, got 'abc'"
    )


def test_number_as_string_is_not_a_number() -> None:
    text = THREE_VESSELS + "current: {u_c: '1.0'}\n"
    assert error_of("x.yaml", text) == "x.yaml: current.u_c: expected a number, got '1.0'"


def test_non_finite_numbers_and_non_string_keys() -> None:
    assert error_of("x.yaml", THREE_VESSELS + "current: {u_c: .inf}\n") == (
        "x.yaml: current.u_c: expected a finite number, got .inf"
    )
    assert error_of("y.yaml", THREE_VESSELS + "time: {1: 2}\n") == (
        "y.yaml: time.1: unknown key (valid keys: step, duration, control_step)"
    )


def test_out_of_range() -> None:
    assert error_of("x.yaml", THREE_VESSELS + "time: {step: -0.1}\n") == (
        "x.yaml: time.step: expected a number > 0, got -0.1"
    )
    assert error_of("y.yaml", THREE_VESSELS + "seed: -1\n") == (
        "y.yaml: seed: expected a number >= 0, got -1"
    )
    assert error_of("z.yaml", THREE_VESSELS + "fleet_defaults: {fmu: {solver: {atol: 0}}}\n") == (
        "z.yaml: fleet_defaults.fmu.solver.atol: expected a number > 0, got 0"
    )


def test_choice_out_of_a_fixed_set() -> None:
    text = THREE_VESSELS + "fleet_defaults: {fmu: {solver: {method: euler}}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: fleet_defaults.fmu.solver.method: expected 'rk4' or 'cvode', got 'euler'"
    )


def test_log_compression_out_of_its_set() -> None:
    assert error_of("x.yaml", THREE_VESSELS + "log: {compression: gzip}\n") == (
        "x.yaml: log.compression: expected 'none', 'lz4' or 'zstd', got 'gzip'"
    )


def test_missing_required_key() -> None:
    text = THREE_VESSELS.replace("{id: v3, path: {type: circle, radius: 50.0}}", "{id: v3}")
    assert error_of("x.yaml", text) == "x.yaml: vessels[2].path: required key is missing"


def test_unknown_path_type_suggests_the_nearest() -> None:
    text = THREE_VESSELS.replace("type: circle, radius: 50.0", "type: circel, radius: 50.0")
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[2].path.type: expected one of 'circle', 'arc', 'line', 'lawnmower', "
        "'sequence', got 'circel' (did you mean 'circle'?)"
    )


def test_bad_yaml_names_the_line() -> None:
    text = "name: t\nseed: 1\n  time: 2\nvessels: []\n"
    assert error_of("x.yaml", text) == "x.yaml: line 3: invalid YAML: mapping values are not allowed here"


def test_duplicate_yaml_key_is_an_error() -> None:
    text = "name: t\nseed: 1\nseed: 2\n"
    assert error_of("x.yaml", text) == "x.yaml: line 3: invalid YAML: duplicate key 'seed'"


def test_keys_merged_from_an_anchor_may_be_overridden() -> None:
    text = (
        "name: t\nvessels:\n"
        "  - {id: v1, path: {type: line}, initial: &start {x: 1.0, y: 2.0}}\n"
        "  - {id: v2, path: {type: line}, initial: {<<: *start, x: 5.0}}\n"
    )
    vessels = load_scenario(write("x.yaml", text)).vessels
    assert (vessels[1].initial.x, vessels[1].initial.y) == (5.0, 2.0)


def test_missing_file() -> None:
    assert error_of("nope.yaml") == "nope.yaml: file not found"


def test_top_level_must_be_a_mapping() -> None:
    assert error_of("x.yaml", "- 1\n- 2\n") == "x.yaml: expected a mapping of scenario keys, got [1, 2]"
    assert error_of("y.yaml", "") == "y.yaml: empty file, expected a mapping of scenario keys"


def test_extends_cycle() -> None:
    write("a.yaml", "extends: sub/b.yaml\nname: a\n")
    write("sub/b.yaml", "extends: ../a.yaml\nname: b\n")
    assert error_of("a.yaml") == "sub/b.yaml: extends: cycle a.yaml -> sub/b.yaml -> a.yaml"


def test_extends_missing_file() -> None:
    assert error_of("x.yaml", "extends: base.yaml\nname: x\n") == (
        "x.yaml: extends: file not found: base.yaml"
    )


def test_error_in_a_base_file_names_the_base_file() -> None:
    write("base.yaml", THREE_VESSELS + "controller: {v_L: -1.0}\n")
    assert error_of("x.yaml", "extends: base.yaml\nname: x\n") == (
        "base.yaml: controller.v_L: expected a number > 0, got -1.0"
    )


def test_both_edges_and_topology() -> None:
    text = THREE_VESSELS + "graph: {edges: [[v1, v2], [v2, v3]], topology: line}\n"
    assert error_of("x.yaml", text) == "x.yaml: graph: give exactly one of 'edges' or 'topology'"


def test_unknown_vessel_in_an_edge() -> None:
    text = THREE_VESSELS + "graph: {edges: [[v1, v2], [v2, v9]]}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: graph.edges[1]: unknown vessel id 'v9' (the vessels are v1, v2, v3)"
    )


def test_self_loop_and_duplicate_edge() -> None:
    assert error_of("x.yaml", THREE_VESSELS + "graph: {edges: [[v1, v1]]}\n") == (
        "x.yaml: graph.edges[0]: self-loop: an edge joins two different vessels, got [v1, v1]"
    )
    assert error_of("y.yaml", THREE_VESSELS + "graph: {edges: [[v1, v2], [v2, v3], [v2, v1]]}\n") == (
        "y.yaml: graph.edges[2]: duplicate edge v2-v1 (same as graph.edges[0])"
    )


def test_disconnected_graph_is_caught_by_check() -> None:
    text = THREE_VESSELS + "graph: {edges: [[v1, v2]]}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: graph: communication graph is disconnected: vessels {2} cannot reach vessel 0 "
        "(vessel numbers: 0 = v1, 1 = v2, 2 = v3)"
    )


def test_ring_needs_three_vessels() -> None:
    text = "name: t\ngraph: {topology: ring}\nvessels:\n" + "".join(
        f"  - {{id: v{i}, path: {{type: line}}}}\n" for i in (1, 2)
    )
    assert error_of("x.yaml", text) == (
        "x.yaml: graph.topology: ring topology needs at least 3 vessels, got 2"
    )


def test_duplicate_vessel_ids() -> None:
    text = THREE_VESSELS.replace("{id: v3,", "{id: v1,")
    assert error_of("x.yaml", text) == "x.yaml: vessels[2].id: duplicate vessel id 'v1' (also vessels[0].id)"


def test_vessel_id_must_fit_in_a_zenoh_key() -> None:
    text = THREE_VESSELS.replace("{id: v3,", "{id: 'v/3',")
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[2].id: expected a vessel id of letters, digits and '_' "
        "(it becomes part of Zenoh keys), got 'v/3'"
    )


def test_duration_not_a_whole_number_of_steps() -> None:
    text = THREE_VESSELS + "time: {step: 0.3, duration: 1.0}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: time.duration: expected a whole number of steps of 0.3 s, "
        "got 1 s = 3.333333333 steps"
    )


def test_sigma_third_entry_must_be_zero() -> None:
    text = THREE_VESSELS + "controller: {gains: {Sigma: [1.0e-3, 1.0e-3, 1.0e-3]}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: controller.gains.Sigma: expected a list of 3 numbers [s1, s2, 0] with s1, s2 > 0 "
        "(the current has no yaw component), got [0.001, 0.001, 0.001]"
    )


def test_per_vessel_gain_needs_one_value_per_vessel() -> None:
    text = THREE_VESSELS + "controller: {gains: {E: [0.1, 0.2]}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: controller.gains.E: expected a positive number or a list of 3 (one per vessel), "
        "got a list of 2"
    )


def test_fmu_file_must_exist_relative_to_the_scenario() -> None:
    text = THREE_VESSELS + "fleet_defaults: {fmu: {path: ship.fmu}}\n"
    assert error_of("cfg/x.yaml", text) == (
        "cfg/x.yaml: fleet_defaults.fmu.path: FMU file not found: cfg/ship.fmu"
    )


def test_unknown_builtin_model() -> None:
    text = THREE_VESSELS + "fleet_defaults: {fmu: {path: 'builtin:vessel3dfo'}}\n"
    assert error_of("x.yaml", text).startswith(
        "x.yaml: fleet_defaults.fmu.path: unknown builtin model 'vessel3dfo' (did you mean 'vessel3dof'?)"
    )


def test_port_map_names_exactly_the_canonical_ports() -> None:
    text = THREE_VESSELS + "fleet_defaults: {fmu: {port_map: {inputs: {tau_w: Fy}}}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: fleet_defaults.fmu.port_map.inputs.tau_w: unknown key (did you mean 'tau_v'?)"
    )
    text = THREE_VESSELS + "fleet_defaults: {fmu: {port_map: {inputs: {tau_u: F, tau_v: F}}}}\n"
    assert error_of("y.yaml", text) == (
        "y.yaml: fleet_defaults.fmu.port_map.inputs.tau_v.variable: "
        "FMU variable 'F' already receives tau_u"
    )
    text = THREE_VESSELS + "fleet_defaults: {fmu: {port_map: {outputs: {x: {variable: X, scale: 0}}}}}\n"
    assert error_of("z.yaml", text) == (
        "z.yaml: fleet_defaults.fmu.port_map.outputs.x.scale: expected a non-zero scale, got 0"
    )


def test_current_parameter_cannot_also_be_set_directly() -> None:
    text = THREE_VESSELS + "fleet_defaults: {fmu: {parameters: {u_c: 2.0}}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: fleet_defaults.fmu.parameters.u_c: FMU parameter 'u_c' receives current.u_c "
        "through current_parameters; set current.u_c instead"
    )


def test_sequence_whose_segments_do_not_join() -> None:
    text = THREE_VESSELS.replace(
        "{type: circle, radius: 50.0}",
        "{type: sequence, segments: [{type: line, length: 10.0}, {type: line, start: [50.0, 0.0]}]}",
    )
    assert error_of("x.yaml", text) == (
        "x.yaml: vessels[2].path: path segment 1 starts at (50.000, 0.000), 40 m from where "
        "segment 0 ends (10.000, 0.000)"
    )


def test_zenoh_client_needs_an_endpoint() -> None:
    text = THREE_VESSELS + "transport: {kind: zenoh, zenoh: {mode: client}}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: transport.zenoh.connect: expected a router endpoint for a zenoh client "
        "(multicast scouting is off)"
    )


def test_log_path_placeholders() -> None:
    text = THREE_VESSELS + "log: {path: 'runs/{scenario}.mcap'}\n"
    assert error_of("x.yaml", text) == (
        "x.yaml: log.path: expected a file name with placeholders {name}, {run_id}, {seed}, "
        "got 'runs/{scenario}.mcap'"
    )


# ---- overrides --------------------------------------------------------------------------------


def test_bad_override_key_suggests_the_valid_one() -> None:
    write("x.yaml", THREE_VESSELS)
    assert error_of("x.yaml", overrides=("controller.gains.Gama=1",)) == (
        "x.yaml: --set controller.gains.Gama=1: controller.gains.Gama: unknown key "
        "(did you mean 'Gamma'?)"
    )
    assert error_of("x.yaml", overrides=("controler.v_L=1",)) == (
        "x.yaml: --set controler.v_L=1: controler: unknown key (did you mean 'controller'?)"
    )


def test_bad_override_value() -> None:
    write("x.yaml", THREE_VESSELS)
    assert error_of("x.yaml", overrides=("controller.gains.K2=abc",)) == (
        "x.yaml: --set controller.gains.K2=abc: controller.gains.K2: "
        "expected a positive number or a list of 3, got 'abc'"
    )
    assert error_of("x.yaml", overrides=("vessels.0.R=[1",)).startswith(
        "x.yaml: --set vessels.0.R=[1: invalid YAML: "
    )


def test_malformed_overrides() -> None:
    write("x.yaml", THREE_VESSELS)
    assert error_of("x.yaml", overrides=("seed",)) == (
        "x.yaml: --set seed: expected KEY=VALUE, e.g. controller.gains.K2=150"
    )
    assert error_of("x.yaml", overrides=("vessels.5.R=2",)) == (
        "x.yaml: --set vessels.5.R=2: vessels: expected an index 0..2 or a vessel id, got '5'"
    )
    # R is absent from the file, so the override creates a mapping there, which is no number
    assert error_of("x.yaml", overrides=("vessels.0.R.x=2",)) == (
        "x.yaml: --set vessels.0.R.x=2: vessels[0].R: expected a number, got {x: 2}"
    )


def test_override_into_a_scalar_is_refused() -> None:
    write("x.yaml", THREE_VESSELS + "seed: 4\n")
    assert error_of("x.yaml", overrides=("seed.x=2",)) == (
        "x.yaml: --set seed.x=2: seed: is 4, which has no key 'x'"
    )


def test_overrides_set_numbers_lists_and_vessels_by_index_or_id() -> None:
    write("x.yaml", THREE_VESSELS)
    scenario = load_scenario(
        "x.yaml",
        [
            "controller.gains.K2=150",
            "controller.gains.K1=[0.1, 0.2, 0.3]",
            "vessels.0.R=2",
            "vessels.v3.initial.x=5e1",
            "time.duration=30",
        ],
    )
    assert scenario.controller.gains.K2 == 150.0
    assert scenario.vessels[0].R == 2.0
    assert scenario.vessels[2].initial.x == 50.0
    assert scenario.steps == 300
    resolved = make_plan(scenario).vessels
    assert resolved[1].controller.K1 == (0.1, 0.2, 0.3)
    assert resolved[0].controller.K2 == (150.0, 150.0, 150.0)


# ---- inheritance and merging ------------------------------------------------------------------


def test_extends_chain_with_overrides_lists_replace_and_fmu_deep_merge() -> None:
    write("ship.fmu", "not really an FMU: only its existence is checked here")
    write(
        "base.yaml",
        THREE_VESSELS
        + textwrap.dedent(
            """\
        seed: 1
        time: {step: 0.1, duration: 60.0}
        current: {u_c: 0.5, v_c: 0.25}
        fleet_defaults:
          R: 1.5
          fmu:
            path: ship.fmu
            solver: {method: rk4, substeps: 4}
            parameters: {m_u: 400.0, m_v: 1000.0}
        graph: {edges: [[v1, v2], [v2, v3]]}
        """
        ),
    )
    write(
        "mid/mid.yaml",
        """\
        extends: ../base.yaml
        name: mid
        seed: 2
        fleet_defaults: {fmu: {parameters: {m_v: 900.0}}}
        vessels:
          - {id: a, path: {type: line}}
          - id: b
            path: {type: line, start: [10.0, 0.0]}
            fmu: {solver: {method: cvode}, parameters: {I_r: 700.0}}
        graph: {edges: null, topology: complete}
        """,
    )
    write("top.yaml", "extends: mid/mid.yaml\nname: top\ncurrent: {v_c: -1.0}\n")
    scenario = load_scenario("top.yaml", ["vessels.b.R=3", "controller.v_L=0.5"])

    assert scenario.name == "top" and scenario.seed == 2
    assert (scenario.current.u_c, scenario.current.v_c) == (0.5, -1.0)  # mappings merge
    assert [v.id for v in scenario.vessels] == ["a", "b"]  # the list was replaced
    assert scenario.edge_indices() == [(0, 1)]
    assert (scenario.vessels[0].R, scenario.vessels[1].R) == (1.5, 3.0)
    a, b = (resolve_fmu(v.fmu, scenario.current.u_c, scenario.current.v_c) for v in scenario.vessels)
    assert a.path == b.path == str(Path("ship.fmu").absolute())  # relative to base.yaml
    assert (a.solver.method, a.solver.substeps) == ("rk4", 4)
    assert (b.solver.method, b.solver.substeps) == ("cvode", 4)  # deep merge
    assert dict(a.parameters) == {"m_u": 400.0, "m_v": 900.0, "u_c": 0.5, "v_c": -1.0}
    assert dict(b.parameters) == {"m_u": 400.0, "m_v": 900.0, "I_r": 700.0, "u_c": 0.5, "v_c": -1.0}
    settings = scenario.controller.vessel_settings(scenario, 0, {"X_uu": 1.0, "Y_uv": 1.0, "Y_ur": 1.0, "N_rr": 1.0})
    assert settings.gamma_dot0 == pytest.approx(1.5 * 0.5)


def test_exponent_floats_without_a_dot_are_numbers() -> None:
    scenario = load_scenario(write("x.yaml", THREE_VESSELS + "controller: {gains: {Sigma: [1e-3, 2e-3, 0]}}\n"))
    assert scenario.controller.gains.Sigma == (1e-3, 2e-3, 0.0)


def test_mapping_with_extends_and_overrides_for_batches() -> None:
    write("base/paper_like.yaml", THREE_VESSELS)
    data = {"extends": "paper_like.yaml", "name": "sweep-1", "seed": 5}
    scenario = scenario_from_mapping(data, "batch.yaml[1]", base_dir="base", overrides=["vessels.v2.R=2"])
    assert (scenario.name, scenario.seed, scenario.vessels[1].R) == ("sweep-1", 5, 2.0)
    assert data == {"extends": "paper_like.yaml", "name": "sweep-1", "seed": 5}  # not mutated
    with pytest.raises(ConfigError) as caught:
        scenario_from_mapping({"name": "x", "vessels": [{"id": "v1", "path": {"type": "line"}}],
                               "sed": 1}, "batch.yaml[2]")
    assert str(caught.value) == "batch.yaml[2]: sed: unknown key (did you mean 'seed'?)"
    with pytest.raises(ConfigError) as caught:
        scenario_from_mapping({"extends": "paper_like.yaml", "name": "s", "seed": -2},
                              "batch.yaml[3]", base_dir="base")
    assert str(caught.value) == "batch.yaml[3]: seed: expected a number >= 0, got -2"
    write("base/broken.yaml", THREE_VESSELS + "time: {step: 0}\n")
    with pytest.raises(ConfigError) as caught:
        scenario_from_mapping({"extends": "broken.yaml", "name": "s"}, "batch.yaml[4]", base_dir="base")
    assert str(caught.value) == "base/broken.yaml: time.step: expected a number > 0, got 0"


def test_topologies_over_vessel_order() -> None:
    vessels = [{"id": f"v{i}", "path": {"type": "line"}} for i in range(4)]
    edges = {
        topology: scenario_from_mapping(
            {"name": "t", "vessels": vessels, "graph": {"topology": topology}}
        ).edge_indices()
        for topology in ("line", "ring", "star", "complete")
    }
    assert edges["line"] == [(0, 1), (1, 2), (2, 3)]
    assert sorted(edges["ring"]) == [(0, 1), (0, 3), (1, 2), (2, 3)]
    assert edges["star"] == [(0, 1), (0, 2), (0, 3)]
    assert sorted(edges["complete"]) == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]


def test_drawn_estimates_are_thirty_percent_off_with_seeded_signs() -> None:
    scenario = load_scenario(CONFIGS / "paper.yaml")
    truth = (1.0, -1.0, -23.1, -926.0, 227.6, -1764.2)
    patterns = []
    for vessel in make_plan(scenario).vessels:
        s = vessel.controller
        signs = estimate_signs(2007, vessel.index, 6)
        expected = tuple(t * (1 + 0.3 * sign) for t, sign in zip(truth, signs))
        assert s.nu_c_hat0 + s.phi_hat0 == pytest.approx(expected, rel=1e-15)
        patterns.append(signs)
    assert len(set(patterns)) == 3  # independent per vessel (for this seed)
    again = make_plan(load_scenario(CONFIGS / "paper.yaml")).vessels
    assert [v.controller for v in again] == [v.controller for v in make_plan(scenario).vessels]
    other_seed = make_plan(load_scenario(CONFIGS / "paper.yaml", ["seed=1"])).vessels
    assert [v.controller.phi_hat0 for v in other_seed] != [v.controller.phi_hat0 for v in again]


def test_explicit_estimates_and_per_vessel_gains() -> None:
    write(
        "x.yaml",
        THREE_VESSELS
        + "controller: {gains: {E: [0.1, 0.2, 0.3], K1: [1, 2, 3]}}\n"
        + "fleet_defaults: {initial_estimates: {nu_c_hat: [0.5, 0.5], phi_hat: [1, 2, 3, 4]}}\n",
    )
    resolved = make_plan(load_scenario("x.yaml")).vessels
    assert [v.controller.e for v in resolved] == [0.1, 0.2, 0.3]
    assert resolved[2].controller.K1 == (1.0, 2.0, 3.0)
    assert resolved[1].controller.nu_c_hat0 == (0.5, 0.5)
    assert resolved[1].controller.phi_hat0 == (1.0, 2.0, 3.0, 4.0)
    assert resolved[1].neighbours == ("v1", "v3")


# ---- round trip and shipped scenarios --------------------------------------------------------


@pytest.mark.parametrize("name", sorted(p.name for p in CONFIGS.glob("*.yaml")))
def test_shipped_scenario_loads_and_round_trips(name: str) -> None:
    scenario = load_scenario(CONFIGS / name)
    write("resolved.yaml", scenario.to_yaml())
    assert load_scenario("resolved.yaml") == scenario


def test_round_trip_keeps_strings_that_look_like_numbers() -> None:
    write("x.yaml", THREE_VESSELS + "description: '1e3'\nfleet_defaults: {fmu: {parameters: {'2e5': 1}}}\n")
    scenario = load_scenario("x.yaml", ["fleet_defaults.fmu.current_parameters=null"])
    write("resolved.yaml", scenario.to_yaml())
    assert load_scenario("resolved.yaml") == scenario
    assert scenario.description == "1e3"


def test_round_trip_keeps_overrides_and_absolute_fmu_paths() -> None:
    write("models/ship.fmu", "stand-in file")
    write("cfg/x.yaml", THREE_VESSELS + "fleet_defaults: {fmu: {path: ../models/ship.fmu}}\n")
    scenario = load_scenario("cfg/x.yaml", ["vessels.1.R=2.5", "graph.topology=star"])
    Path("elsewhere").mkdir()
    write("elsewhere/resolved.yaml", scenario.to_yaml())
    reloaded = load_scenario("elsewhere/resolved.yaml")
    assert reloaded == scenario
    assert reloaded.vessels[0].fmu.path == str(Path("models/ship.fmu").absolute())
    assert reloaded.vessels[1].R == 2.5 and reloaded.graph.topology == "star"


def test_paper_scenario_is_section_7() -> None:
    scenario = load_scenario(CONFIGS / "paper.yaml")
    assert scenario.edge_indices() == [(0, 1), (1, 2)]
    assert (scenario.time.step, scenario.steps) == (0.1, 6000)
    assert (scenario.current.u_c, scenario.current.v_c) == (1.0, -1.0)
    resolved = make_plan(scenario).vessels
    for i, vessel in enumerate(resolved, start=1):
        spec = scenario.vessels[i - 1]
        assert spec.path.radius == 20.0 + 10.0 * i and spec.path.direction == "ccw"
        assert vessel.initial == (50.0 + 10 * i, 10.0 * (i - 1), math.pi / 2, 0.0, 0.0, 0.0)
        assert pytest.approx((2 + i) / 3, rel=1e-15) == vessel.controller.R
        assert vessel.controller.gamma_dot0 == pytest.approx(vessel.controller.R * 0.4, rel=1e-15)
        c = vessel.controller
        assert (c.K1, c.K2) == ((0.0375,) * 3, (200.0,) * 3)
        assert (c.Sigma, c.Gamma) == ((1e-3, 1e-3, 0.0), (50.0, 100.0, 100.0, 100.0))
        assert (c.e, c.b, c.d, c.v_L) == (0.1, 1.0, 0.01, 0.4)
    assert dict(resolved[0].fmu.parameters) == {
        "m_u": 421.8, "m_v": 1008.1, "I_r": 690.5, "X_u": -0.5, "X_uu": -23.1, "Y_uv": -926.0,
        "Y_ur": 227.6, "N_r": -0.26, "N_rr": -1764.2, "u_c": 1.0, "v_c": -1.0,
    }


def test_minimal_scenario_gets_the_paper_defaults() -> None:
    minimal = scenario_from_mapping(
        {"name": "m", "vessels": [{"id": "v1", "path": {"type": "circle", "radius": 30.0}}]}
    )
    paper = load_scenario(CONFIGS / "paper.yaml")
    assert minimal.controller == paper.controller
    assert minimal.fleet_defaults.fmu.solver == paper.fleet_defaults.fmu.solver
    assert minimal.time == paper.time


# ---- cosim check ------------------------------------------------------------------------------


def test_check_prints_a_summary(capsys: pytest.CaptureFixture[str]) -> None:
    assert cosim_main(["check", str(CONFIGS / "paper.yaml"), "--set", "time.duration=60"]) == 0
    out = capsys.readouterr().out
    assert "scenario 'paper-section7' is valid" in out
    assert "graph      edges: v1-v2, v2-v3" in out
    assert "time       600 steps of 0.1 s = 60 s" in out
    assert cosim_main(["check", str(CONFIGS / "line5.yaml"), "--resolved"]) == 0
    write("resolved.yaml", capsys.readouterr().out)
    assert load_scenario("resolved.yaml") == load_scenario(CONFIGS / "line5.yaml")


def test_check_reports_the_error_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    write("x.yaml", THREE_VESSELS)
    assert cosim_main(["check", "x.yaml", "--set", "vessels.1.pth=1"]) == 2
    assert capsys.readouterr().err == (
        "cosim: error: x.yaml: --set vessels.1.pth=1: vessels[1].pth: unknown key "
        "(did you mean 'path'?)\n"
    )


def test_current_in_polar_form_defines_u_c_and_v_c_over_any_base() -> None:
    paper = CONFIGS / "paper.yaml"
    scenario = load_scenario(paper, ["current.speed=2.0", "current.direction_deg=-60"])
    assert scenario.current.u_c == pytest.approx(1.0, abs=1e-15)
    assert scenario.current.v_c == pytest.approx(-math.sqrt(3.0), abs=1e-15)
    assert make_plan(scenario).vessels[0].fmu.parameters["v_c"] == scenario.current.v_c
    with pytest.raises(ConfigError) as caught:
        load_scenario(paper, ["current.speed=2.0"])
    assert str(caught.value).endswith(
        "current.direction_deg: expected both speed and direction_deg for a current in polar form"
    )
