"""Multirate time: `time.control_step` runs each agent's law and plant several times per exchange.

Checked here: the key's one-line errors; control_step = step is the run without the key, record
for record; a law without messages (LOS) sub-stepped is the single-rate run at the control step,
bit for bit; the CPF fleet approaches the monolithic continuous-time reference as the control
step shrinks while the exchange stays at 0.1 s; the same over Zenoh as in process. Tick by tick
against an independent implementation: tests/test_independent_closed_loop.py.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from agents.cpf.controller import CpfController
from agents.cpf.reference import paper_example, simulate_reference
from agents.records import RecordLayout
from agents.vessel_agent import VesselAgent, record_fields
from cosim.config.loading import load_scenario
from cosim.errors import ConfigError
from cosim.locations import CONFIGS
from cosim.log.reader import RunLog, load_run
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO

VESSELS = ("v1", "v2", "v3")


def run(tmp_path: Path, overrides: list[str], scenario: Path = PAPER_SCENARIO, name: str = "run") -> RunLog:
    log_path = tmp_path / f"{name}.mcap"
    run_scenario(load_scenario(scenario, overrides), run_id=name, log_path=log_path, figures=False)
    return load_run(log_path)


def assert_same_records(a: RunLog, b: RunLog, every: int = 1) -> None:
    """Every vessel field, fleet quantity and edge of a's ticks 0, every, 2 every, ... equal b's,
    bit for bit."""
    assert a.vessels.keys() == b.vessels.keys() and a.edges.keys() == b.edges.keys()
    assert len(b.t) == (len(a.t) - 1) * every + 1
    for vessel_id, fields in a.vessels.items():
        for name, values in fields.items():
            assert np.array_equal(values, b.vessels[vessel_id][name][::every]), (vessel_id, name)
    for name, values in a.fleet.items():
        assert np.array_equal(values, b.fleet[name][::every]), name
    for edge, fields in a.edges.items():
        for name, values in fields.items():
            assert np.array_equal(values, b.edges[edge][name][::every]), (edge, name)


# ---- the key ---------------------------------------------------------------------------------


def error_of(overrides: list[str]) -> str:
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, overrides)
    return str(caught.value)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["time.control_step=0.03"], "time.control_step: expected a divisor of time.step = 0.1 s, got 0.03 s"),
        (["time.control_step=0.2"], "time.control_step: expected a divisor of time.step = 0.1 s, got 0.2 s"),
        (["time.control_step=0.0999"], "time.control_step: expected a divisor of time.step = 0.1 s, got 0.0999 s"),
        (["time.step=0.05", "time.control_step=0.1"],
         "time.control_step: expected a divisor of time.step = 0.05 s, got 0.1 s"),
        (["time.control_step=0"], "time.control_step: expected a number > 0, got 0"),
        (["time.control_step=-0.01"], "time.control_step: expected a number > 0, got -0.01"),
        (["time.control_step=fast"], "time.control_step: expected a number, got 'fast'"),
        (["time.control_stp=0.01"], "time.control_stp: unknown key (did you mean 'control_step'?)"),
    ],
)
def test_a_control_step_that_does_not_divide_the_step_is_one_line(overrides, message) -> None:
    # the --set that gave the key is the source named (the last override in every case here)
    assert error_of(overrides) == f"{PAPER_SCENARIO}: --set {overrides[-1]}: {message}"


def test_the_error_names_the_file_and_the_key(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(textwrap.dedent(f"""\
        extends: {PAPER_SCENARIO}
        time: {{step: 0.1, control_step: 0.04}}
    """))
    with pytest.raises(ConfigError) as caught:
        load_scenario(path)
    assert str(caught.value) == f"{path}: time.control_step: expected a divisor of time.step = 0.1 s, got 0.04 s"


def test_control_steps_resolve_to_whole_sub_steps_and_stay_out_of_the_resolved_scenario(tmp_path) -> None:
    for control_step, sub_steps in ((0.1, 1), (0.05, 2), (0.02, 5), (0.01, 10), (0.001, 100)):
        time = load_scenario(PAPER_SCENARIO, [f"time.control_step={control_step}"]).time
        assert (time.sub_steps, time.control_period) == (sub_steps, control_step)
    plain = load_scenario(PAPER_SCENARIO)
    assert (plain.time.sub_steps, plain.time.control_period) == (1, 0.1)
    assert "control_step" not in plain.to_yaml()  # case ids hashed from it stay as they were
    stated = load_scenario(PAPER_SCENARIO, ["time.control_step=0.02"])
    resolved = tmp_path / "resolved.yaml"
    resolved.write_text(stated.to_yaml())
    assert load_scenario(resolved).time == stated.time  # and a log's scenario keeps it


def test_the_agent_refuses_a_control_step_that_does_not_divide_its_step() -> None:
    class Law:
        record_fields = MappingProxyType({})
        message_size = 0

    class Plant:
        def outputs(self):
            return np.zeros(6)

    layout = RecordLayout(record_fields({}, (), 0))
    for control_step in (0.03, 0.2, 0.0, -0.1):
        with pytest.raises(ValueError, match=r"^v1: control step .* does not divide the step 0.1 s$"):
            VesselAgent("v1", Plant(), Law(), (), (), layout, step_size=0.1, final_tick=1, control_step=control_step)
    agent = VesselAgent("v1", Plant(), Law(), (), (), layout, step_size=0.1, final_tick=1, control_step=0.1 + 1e-12)
    assert (agent.sub_steps, agent.control_step) == (1, 0.1)  # the single-rate agent exactly


# ---- one sub-step is the single-rate run -------------------------------------------------------


@pytest.mark.parametrize("scenario", [PAPER_SCENARIO, CONFIGS / "los_baseline.yaml"], ids=["cpf", "los"])
def test_control_step_equal_to_the_step_leaves_every_record_as_without_the_key(tmp_path, scenario) -> None:
    without = run(tmp_path, ["time.duration=5"], scenario, "without")
    stated = run(tmp_path, ["time.duration=5", "time.control_step=0.1"], scenario, "stated")
    assert np.array_equal(without.t, stated.t)
    assert_same_records(without, stated)


# ---- sub-steps --------------------------------------------------------------------------------


def test_los_sub_stepped_is_the_single_rate_run_at_the_control_step_bit_for_bit(tmp_path) -> None:
    """LOS sends nothing, so holding neighbour data changes nothing: 10 sub-steps of 0.01 s per
    0.1 s exchange must be, at every exchange, the run exchanging every 0.01 s. Both call the
    plant at the same (integer) * 0.01 s with the same inputs, and the law with the same h."""
    los = CONFIGS / "los_baseline.yaml"
    multirate = run(tmp_path, ["time.duration=5", "time.control_step=0.01"], los, "multirate")
    single = run(tmp_path, ["time.duration=5", "time.step=0.01"], los, "single")
    coarse = run(tmp_path, ["time.duration=5"], los, "coarse")
    assert_same_records(multirate, single, every=10)
    np.testing.assert_allclose(multirate.t, single.t[::10], rtol=0, atol=1e-12)
    # and the sub-steps did something: the single-rate run at 0.1 s is another run
    assert np.abs(multirate.vessels["v1"]["x"] - coarse.vessels["v1"]["x"]).max() > 1e-3


def paper_reference(scenario_log: RunLog, duration: float, seed: int):
    """The continuous-time reference from the paper's example as `agents.cpf.reference` states
    it, checked to start where the co-simulated run starts (state and drawn estimates)."""
    setup = paper_example(seed=seed)
    for i, vessel_id in enumerate(VESSELS):
        f = scenario_log.vessels[vessel_id]
        np.testing.assert_allclose([f["x"][0], f["y"][0], f["psi"][0]], setup.eta0[i], rtol=0, atol=1e-12)
        c0 = [f["gamma"][0], f["gamma_dot"][0], *f["nu_c_hat"][0], *f["phi_hat"][0]]
        np.testing.assert_allclose(c0, setup.c0[i], rtol=1e-14, atol=0)
    return simulate_reference(setup, duration, sample_period=0.5)


def deviations(log: RunLog, reference) -> tuple[np.ndarray, np.ndarray]:
    """Each vessel's largest (position distance, |gamma| difference) from the reference, every 0.5 s."""
    ticks = np.arange(len(reference.t)) * 5
    np.testing.assert_allclose(log.t[ticks], reference.t, rtol=0, atol=1e-9)
    xy = np.stack([np.column_stack((log.vessels[v]["x"][ticks], log.vessels[v]["y"][ticks])) for v in VESSELS], 1)
    gamma = np.column_stack([log.vessels[v]["gamma"][ticks] for v in VESSELS])
    position = np.hypot(*np.moveaxis(xy - reference.eta[:, :, :2], 2, 0)).max(axis=0)
    return position, np.abs(gamma - reference.c[:, :, 0]).max(axis=0)


def test_cpf_approaches_the_continuous_reference_as_the_control_step_shrinks(tmp_path, monkeypatch) -> None:
    """60 s of the paper's example, exchange every 0.1 s. Measured (m, v1 / v2 / v3): positions
    1.32 / 1.38 / 0.86 at control_step 0.1, 0.096 / 0.081 / 0.057 at 0.01 (a factor 14; the run
    exchanging every 0.01 s: the same to 1 mm); gamma 0.021 / 0.023 / 0.023 at 0.01, and 0.094 /
    0.12 / 0.12 with the xi_j held as received (benchmarks/multirate.py: 600 s)."""
    seed = load_scenario(PAPER_SCENARIO).seed
    coarse = run(tmp_path, ["time.duration=60"], name="coarse")
    fine = run(tmp_path, ["time.duration=60", "time.control_step=0.01"], name="fine")
    reference = paper_reference(coarse, 60.0, seed)
    coarse_position, _ = deviations(coarse, reference)
    fine_position, fine_gamma = deviations(fine, reference)
    assert fine_position.max() < 0.15
    assert coarse_position.max() > 10 * fine_position.max()
    assert fine_gamma.max() < 0.04

    # what moving the held xi_j on by the own progress buys: without it the coupling brakes
    # every vessel by about e / R deg xi_dot h / 2 and the formation falls behind along the path
    monkeypatch.setattr(CpfController, "carry_neighbours_forward", False)
    as_received = run(tmp_path, ["time.duration=60", "time.control_step=0.01"], name="as-received")
    _, as_received_gamma = deviations(as_received, reference)
    assert as_received_gamma.min() > 3 * fine_gamma.max()


def test_sub_steps_over_zenoh_equal_in_process(tmp_path) -> None:
    """The sub-steps run inside each agent process: the records are the in-process ones, and the
    control step reaches the agents with the scenario."""
    overrides = ["time.duration=3", "time.control_step=0.02"]
    in_process = run(tmp_path, overrides, name="in-process")
    log_path = tmp_path / "zenoh.mcap"
    sets = [arg for override in overrides for arg in ("--set", override)]
    result = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(PAPER_SCENARIO), *sets, "--transport", "zenoh",
         "--log", str(log_path), "--no-figures"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    zenoh = load_run(log_path)
    assert zenoh.complete and np.array_equal(zenoh.t, in_process.t)
    assert_same_records(in_process, zenoh)
