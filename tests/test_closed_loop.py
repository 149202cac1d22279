"""The paper's closed loop as co-simulated: against Theorem 1's promises, against its own log (a
log reproduces its run), and scored against its plants' own truth. (Against an independent
implementation: tests/test_independent_closed_loop.py.)"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from cosim.config.loading import load_scenario, scenario_from_mapping
from cosim.errors import FmuError
from cosim.log.reader import RunLog, load_run
from cosim.plan import make_plan
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO


def test_paper_example_meets_theorem_1(paper_run: RunLog) -> None:
    """On the paths, at speed, in formation, with the current found, within 600 s."""
    final = paper_run.t[-1]
    assert final == pytest.approx(600.0)
    late = paper_run.t >= 400.0
    for vessel_id, fields in paper_run.vessels.items():
        z1 = np.linalg.norm(fields["z1"], axis=1)
        assert z1[0] > 25.0, vessel_id  # it really starts far off its path
        assert z1[late].max() < 0.5, vessel_id
        assert abs(fields["zeta"][late]).max() < 0.01, vessel_id
        np.testing.assert_allclose(fields["nu_c_hat"][-1], (1.0, -1.0), atol=0.01)
    theta = np.linalg.norm(paper_run.fleet["theta"], axis=1)
    assert theta[late].max() < 0.05
    # V_c is non-increasing in continuous time (eq. 23); sampled with tau held over each tick
    # it may rise by a discretisation error per step, never more.
    V_c = paper_run.fleet["V_c"]
    assert (np.diff(V_c) / V_c[:-1]).max() < 5e-4
    assert V_c[paper_run.t == 100.0][0] < 0.4 * V_c[0]


def test_log_carries_what_reproduces_its_run(tmp_path) -> None:
    first = tmp_path / "first.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO, ["time.duration=5"]), run_id="a", log_path=first, figures=False)
    original = load_run(first)
    replay = scenario_from_mapping(yaml.safe_load(original.scenario_yaml), source=str(first))
    run_scenario(replay, run_id="b", log_path=tmp_path / "second.mcap", figures=False)
    again = load_run(tmp_path / "second.mcap")
    for vessel_id, fields in original.vessels.items():
        for name, values in fields.items():
            assert np.array_equal(values, again.vessels[vessel_id][name]), (vessel_id, name)


def test_main_job_command_writes_log_figures_and_summary(tmp_path) -> None:
    log = tmp_path / "paper.mcap"
    done = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(PAPER_SCENARIO), "--set", "time.duration=3", "--log", str(log)],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "|z1| final" in done.stderr and "u_c hat" in done.stderr
    assert (tmp_path / "paper-trajectories.png").stat().st_size > 10_000
    assert (tmp_path / "paper-errors.png").stat().st_size > 10_000
    assert load_run(log).t[-1] == pytest.approx(3.0)


def test_user_mistake_is_one_line_without_traceback(tmp_path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(PAPER_SCENARIO), "--set", "controller.gains.K2=abc"],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "controller.gains.K2" in lines[0], done.stderr


def test_a_run_never_overwrites_a_file_and_a_bad_fmu_leaves_no_log(tmp_path) -> None:
    existing = tmp_path / "kept.mcap"
    existing.write_bytes(b"results of yesterday")
    done = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(PAPER_SCENARIO), "--set", "time.duration=1", "--log", str(existing)],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == (
        f"cosim: error: {existing}: a file is already there; choose another log path or remove it"
    )
    assert existing.read_bytes() == b"results of yesterday"

    not_an_fmu = tmp_path / "hull.fmu"
    not_an_fmu.write_text("not a zip")
    log = tmp_path / "never.mcap"
    scenario = load_scenario(PAPER_SCENARIO, [f"vessels.1.fmu.path={not_an_fmu}", "time.duration=1"])
    with pytest.raises(FmuError) as error:
        run_scenario(scenario, run_id="bad", log_path=log, figures=False)
    assert str(error.value) == f"{not_an_fmu}: not an FMU (not a zip archive)"
    assert not log.exists()


def test_estimates_are_scored_against_the_plants_own_parameters(tmp_path) -> None:
    """Changing a plant parameter changes the truth the estimates start from and are scored
    against: there is no second copy of it in the controller's settings."""
    changed = load_scenario(PAPER_SCENARIO, ["vessels.1.fmu.parameters.X_uu=-30.0", "time.duration=1"])
    plan = make_plan(changed)
    truths = [v.controller.truth for v in plan.vessels]
    assert truths[0].phi_u == (-23.1, -926.0, 227.6, -1764.2)
    assert truths[1].phi_u == (-30.0, -926.0, 227.6, -1764.2)
    assert truths[1].current == (1.0, -1.0)
    # estimates start exactly 30 % off the plant's value
    assert abs(plan.vessels[1].controller.phi_hat0[0] / -30.0 - 1.0) == pytest.approx(0.3)
    result = run_scenario(changed, run_id="truth", log_path=tmp_path / "run.mcap", figures=False)
    phi_hat = result.log.vessels["v2"]["phi_hat"][-1]
    truth = np.array(truths[1].phi_u)
    assert result.metrics["v2.phi_error"] == pytest.approx(np.linalg.norm(phi_hat - truth) / np.linalg.norm(truth))
