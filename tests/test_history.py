"""The run's in-memory history against its log read back: the same metrics to the bit, and
the same arrays for every field it keeps."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from cosim.config.loading import load_scenario
from cosim.log.reader import RunLog, load_run
from cosim.plan import make_plan
from cosim.plots import plot_cpf_errors, plot_trajectories
from cosim.run import run_scenario

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
PAPER_SCENARIO = CONFIGS / "paper.yaml"
LINKS = (
    "links={default: {loss: {model: bernoulli, p: 0.3}}, edges: {"
    "v2->v3: {loss: {model: gilbert_elliott, p_good_to_bad: 0.05, p_bad_to_good: 0.2},"
    " delay: {ticks: 2, jitter_ticks: 3}}, v3->v2: {period: 5, delay: {ticks: 1}}}}"
)


def bits(value: float) -> bytes:
    return struct.pack("<d", value)


def assert_kept_as_read_back(kept: RunLog, read: RunLog, history_fields: tuple[str, ...]) -> None:
    """Every array the history holds is the read-back one, byte for byte, and it holds exactly
    the controller type's history fields of each vessel (so it is not the log read back)."""
    assert kept.ticks.tobytes() == read.ticks.tobytes() and kept.t.tobytes() == read.t.tobytes()
    assert kept.vessel_ids == read.vessel_ids and kept.complete and read.complete
    assert kept.scenario_yaml == read.scenario_yaml and kept.run.items() <= read.run.items()
    for vessel_id, fields in kept.vessels.items():
        assert tuple(fields) == history_fields and set(fields) < set(read.vessels[vessel_id])
        for name, values in fields.items():
            expected = read.vessels[vessel_id][name]
            assert (values.shape, values.dtype) == (expected.shape, expected.dtype), (vessel_id, name)
            assert np.ascontiguousarray(values).tobytes() == expected.tobytes(), (vessel_id, name)
    assert kept.fleet.keys() == read.fleet.keys()
    for name, values in kept.fleet.items():
        assert np.ascontiguousarray(values).tobytes() == read.fleet[name].tobytes(), name
    assert kept.edges.keys() == read.edges.keys()
    for edge, fields in kept.edges.items():
        assert set(fields) == set(read.edges[edge]) - {"value"}, edge
        for name, values in fields.items():
            assert np.ascontiguousarray(values).tobytes() == read.edges[edge][name].tobytes(), (edge, name)
    assert kept.paths.keys() == read.paths.keys()
    for vessel_id, points in kept.paths.items():
        assert points.tobytes() == read.paths[vessel_id].tobytes(), vessel_id


@pytest.mark.parametrize(
    ("config", "settings"),
    [("paper.yaml", []), ("paper.yaml", [LINKS, "time.duration=200"]), ("los_baseline.yaml", ["time.duration=200"])],
    ids=["paper", "links", "los"],
)
def test_metrics_in_the_run_are_those_of_the_log_read_back(tmp_path: Path, config: str, settings: list[str]) -> None:
    scenario = load_scenario(CONFIGS / config, settings)
    result = run_scenario(scenario, log_path=tmp_path / "run.mcap", figures=False)
    read = load_run(result.log_path)
    plan = make_plan(scenario)
    assert_kept_as_read_back(result.log, read, plan.controller.history_fields)
    recomputed = plan.controller.metrics(read, [v.controller for v in plan.vessels])
    assert result.metrics.keys() == recomputed.keys()
    assert {k: bits(v) for k, v in result.metrics.items()} == {k: bits(v) for k, v in recomputed.items()}
    assert any(key.startswith("link.") for key in recomputed) == (LINKS in settings)


def test_figures_from_the_run_are_those_of_the_log_read_back(tmp_path: Path) -> None:
    scenario = load_scenario(PAPER_SCENARIO, ["time.duration=60"])
    result = run_scenario(scenario, log_path=tmp_path / "run.mcap", figures=False)
    read = load_run(result.log_path)
    for plot in (plot_trajectories, plot_cpf_errors):
        kept, back = plot(result.log, tmp_path / "kept.png"), plot(read, tmp_path / "read.png")
        assert kept.read_bytes() == back.read_bytes(), plot.__name__
