"""Generated fleets (`fleet:`): exactly the explicit vessel lists they stand for, one-line
errors naming the key, the resolved scenario listing every vessel, and a short run."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from cosim.batch.loading import load_batch
from cosim.batch.runner import run_batch
from cosim.config.loading import load_scenario
from cosim.locations import CONFIGS
from cosim.run import run_scenario

from scenario_files import error_of, in_tmp, write  # noqa: F401 - in_tmp is an autouse fixture

PI_2 = 1.5707963267948966

#: The paper's fleet as a pattern: circles of 30, 40, 50 m, starts (60 + 10 i, 10 i, pi/2).
PAPER_FLEET = f"""\
extends: {CONFIGS / "paper.yaml"}
vessels: null
fleet:
  count: 3
  pattern: {{type: concentric_circles, radius: 30.0, spacing: 10.0}}
  start: {{type: line, origin: [60.0, 0.0], step: [10.0, 10.0], psi: {PI_2}}}
"""

MINIMAL = """\
name: t
fleet:
  count: 4
  pattern: {type: concentric_circles, radius: 30.0, spacing: 10.0}
graph: {topology: ring}
"""






# ---- a generated fleet is the explicit one ------------------------------------------------------


def test_the_papers_fleet_generated_is_the_papers_scenario() -> None:
    generated = load_scenario(write("gen.yaml", PAPER_FLEET))
    assert generated == load_scenario(CONFIGS / "paper.yaml")  # every vessel, the graph, all of it
    assert [v.id for v in generated.vessels] == ["v1", "v2", "v3"]
    assert [v.R for v in generated.vessels] == [1.0, 4 / 3, 5 / 3]


@pytest.mark.parametrize(
    "explicit, fleet",
    [
        ("circles8.yaml", f"""
            count: 8
            pattern: {{type: concentric_circles, radius: 30.0, spacing: 10.0}}
            start: {{type: line, origin: [60.0, 0.0], step: [10.0, 10.0], psi: {PI_2}}}
         """),
        # parallel eastbound lines 10 m apart, starts staggered by 5 m a vessel
        ("ring8.yaml", f"""
            count: 8
            pattern: {{type: parallel_lines, origin: [0.0, 0.0], step: [10.0, 0.0], heading: {PI_2}}}
            start: {{type: line, origin: [4.0, 0.0], step: [10.0, -5.0], psi: {PI_2}}}
         """),
    ],
)
def test_shipped_explicit_fleets_are_generated_exactly(explicit: str, fleet: str) -> None:
    body = textwrap.indent(textwrap.dedent(fleet).strip(), "  ")
    generated = load_scenario(write("gen.yaml", f"extends: {CONFIGS / explicit}\nvessels: null\nfleet:\n{body}\n"))
    assert generated == load_scenario(CONFIGS / explicit)


def test_offset_starts_and_padded_ids_equal_a_hand_written_list() -> None:
    generated = load_scenario(write("gen.yaml", """\
        name: t
        fleet_defaults: {initial: {u_r: 0.5}}
        fleet:
          count: 10
          pattern: {type: concentric_circles, center: [5.0, -5.0], radius: 30.0, spacing: 10.0}
          start: {type: offset, along: 0.0, lateral: -30.0, heading: 0.25}
          id_prefix: boat_
        """))
    rows = "\n".join(
        f"  - {{id: boat_{n:02d}, path: {{type: circle, radius: {radius}, center: [5.0, -5.0]}}, R: {radius / 30.0!r},"
        f" initial: {{x: {5.0 + radius + 30.0}, y: -5.0, psi: {PI_2 + 0.25!r}}}}}"
        for n, radius in ((n, 30.0 + 10.0 * (n - 1)) for n in range(1, 11))
    )
    explicit = load_scenario(write("explicit.yaml", f"name: t\nfleet_defaults: {{initial: {{u_r: 0.5}}}}\nvessels:\n{rows}\n"))
    assert generated == explicit
    assert [v.id for v in generated.vessels][::9] == ["boat_01", "boat_10"]
    assert generated.vessels[9].initial.u_r == 0.5  # fleet_defaults lie under every generated vessel


def test_parallel_lines_abreast_and_an_offset_start() -> None:
    scenario = load_scenario(write("gen.yaml", """\
        name: t
        fleet:
          count: 3
          pattern: {type: parallel_lines, origin: [0.0, 0.0], step: [0.0, -20.0], length: 500.0}
          start: {along: -10.0, lateral: 4.0}
        """))
    assert [(v.path.start, v.path.heading, v.path.length, v.R) for v in scenario.vessels] == [
        ((0.0, y), 0.0, 500.0, 1.0) for y in (0.0, -20.0, -40.0)
    ]
    assert [(v.initial.x, v.initial.y, v.initial.psi) for v in scenario.vessels] == [
        (-10.0, 4.0 + y, 0.0) for y in (0.0, -20.0, -40.0)
    ]
    assert scenario.edge_indices() == [(0, 1), (1, 2)]  # the default graph, a line, in id order


def test_the_resolved_scenario_lists_every_vessel_and_reads_back_equal() -> None:
    scenario = load_scenario(write("gen.yaml", MINIMAL), ["fleet.count=5"])
    text = scenario.to_yaml()
    assert "fleet:" not in text and text.count("- id: v") == 5
    assert load_scenario(write("resolved.yaml", text)) == scenario
    assert scenario.edge_indices() == [(0, 1), (1, 2), (2, 3), (3, 4), (0, 4)]


# ---- one line per mistake -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, overrides, message",
    [
        (MINIMAL + "vessels: [{id: a, path: {type: circle, radius: 5.0}}]\n", (),
         "x.yaml: fleet: give either 'fleet' or 'vessels', not both: a generated fleet's vessels are"
         " not listed or set one by one (set the other to null to replace an inherited one)"),
        (MINIMAL, ("vessels.v2.R=2",),
         "x.yaml: fleet: give either 'fleet' or 'vessels', not both: a generated fleet's vessels are"
         " not listed or set one by one (set the other to null to replace an inherited one)"),
        ("name: t\n", (), "x.yaml: vessels: required key is missing: a list of vessels, or a 'fleet' section to generate them"),
        (MINIMAL, ("fleet=null",),
         "x.yaml: vessels: required key is missing: a list of vessels, or a 'fleet' section to generate them"),
        (MINIMAL.replace("fleet:", "flet:"), (), "x.yaml: flet: unknown key (did you mean 'fleet'?)"),
        (MINIMAL, ("fleet.cont=3",), "x.yaml: --set fleet.cont=3: fleet.cont: unknown key (did you mean 'count'?)"),
        (MINIMAL, ("fleet.count=0",), "x.yaml: --set fleet.count=0: fleet.count: expected a number >= 1, got 0"),
        (MINIMAL, ("fleet.count=2",), "x.yaml: graph.topology: ring topology needs at least 3 vessels, got 2"),
        (MINIMAL, ("fleet.pattern.type=concentric_circle",),
         "x.yaml: --set fleet.pattern.type=concentric_circle: fleet.pattern.type: expected one of"
         " 'concentric_circles', 'parallel_lines', got 'concentric_circle' (did you mean 'concentric_circles'?)"),
        (MINIMAL.replace("type: concentric_circles, ", ""), (),
         "x.yaml: fleet.pattern.type: required key is missing: one of 'concentric_circles', 'parallel_lines'"),
        (MINIMAL, ("fleet.pattern.spacing=-10",),
         "x.yaml: --set fleet.pattern.spacing=-10: fleet.pattern.spacing: expected a number > 0, got -10"),
        (MINIMAL, ("fleet.pattern={type: parallel_lines, step: [10.0, 0.0]}",),
         "x.yaml: --set fleet.pattern={type: parallel_lines, step: [10.0, 0.0]}: fleet.pattern.step:"
         " expected a step across the heading: these lines would lie on one another"),
        (MINIMAL, ("fleet.start={type: line, origin: [0, 0]}",),
         "x.yaml: --set fleet.start={type: line, origin: [0, 0]}: fleet.start.step: required key is missing"),
        (MINIMAL, ("fleet.start.type=grid",),
         "x.yaml: --set fleet.start.type=grid: fleet.start.type: expected one of 'offset', 'line', got 'grid'"),
        (MINIMAL, ("fleet.id_prefix=v-",),
         "x.yaml: --set fleet.id_prefix=v-: fleet.id_prefix: expected an id prefix of letters, digits and '_', got 'v-'"),
        (MINIMAL, ("fleet=[1, 2]",), "x.yaml: --set fleet=[1, 2]: fleet: expected a mapping, got [1, 2]"),
    ],
)
def test_mistakes_are_named_in_one_line(text: str, overrides: tuple[str, ...], message: str) -> None:
    assert error_of("x.yaml", text, overrides) == message


def test_an_inherited_list_must_be_dropped_in_the_file_that_generates() -> None:
    write("gen.yaml", PAPER_FLEET.replace("vessels: null\n", ""))
    assert error_of("gen.yaml").startswith("gen.yaml: fleet: give either 'fleet' or 'vessels', not both")


# ---- the shipped hundred, and a short run ---------------------------------------------------------


def test_fleet100_states_a_hundred_vessels() -> None:
    scenario = load_scenario(CONFIGS / "fleet100.yaml")
    ids = [v.id for v in scenario.vessels]
    assert len(ids) == 100 and (ids[0], ids[-1]) == ("v001", "v100")
    assert scenario.edge_indices() == [(0, j) for j in range(1, 100)]  # the star around v001
    radii = np.array([v.path.radius for v in scenario.vessels])
    assert np.allclose(np.diff(radii), radii[1] - radii[0])
    assert [v.R for v in scenario.vessels] == list(radii / radii[0])


def test_a_generated_fleet_of_twenty_runs_in_process(tmp_path: Path) -> None:
    scenario = load_scenario(CONFIGS / "fleet100.yaml", ["fleet.count=20", "time.duration=10"])
    result = run_scenario(scenario, log_path=tmp_path / "f20.mcap", figures=False)
    assert result.ticks == 101 and result.log.complete
    assert result.log.vessel_ids == [f"v{n:02d}" for n in range(1, 21)]
    assert sorted(result.log.edges) == sorted(
        [(a, b) for j in range(2, 21) for a, b in (("v01", f"v{j:02d}"), (f"v{j:02d}", "v01"))]
    )
    z1 = np.array([np.linalg.norm(result.log.vessels[v]["z1"], axis=1) for v in result.log.vessel_ids])
    assert np.isfinite(z1).all() and (z1[:, -1] < z1[:, 0]).all()  # every vessel closing on its path
    assert np.isfinite(result.metrics["theta_final"])


def test_a_batch_sweeps_the_size_of_a_generated_fleet(tmp_path: Path) -> None:
    write("sizes.yaml", f"""\
        name: sizes
        base: {CONFIGS / "fleet100.yaml"}
        set: {{time.duration: 1.0}}
        sweep:
          grid: {{fleet.count: [3, 7]}}
        """)
    result = run_batch(load_batch("sizes.yaml"), output=tmp_path / "out", workers=1, plots=False,
                       console=Console(quiet=True))
    assert list(result.table["status"]) == ["ok", "ok"], list(result.table["error"])
    assert list(result.table["vessels"]) == [3, 7]
