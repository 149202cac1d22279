"""The paper's closed loop as co-simulated: against an independent numpy lockstep loop, against
Theorem 1's promises, and against its own log (a log reproduces its run)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from agents.cpf.model import VesselParameters
from agents.cpf.reference import FleetSetup, simulate_sampled
from agents.registry import law_kind
from cosim.config.loading import load_scenario, scenario_from_mapping
from cosim.log.reader import RunLog, load_run
from cosim.run import run_scenario
from conftest import PAPER_SCENARIO


def fleet_setup(scenario) -> FleetSetup:
    """The scenario's fleet as the numpy reference sees it: same laws, same initial states."""
    kind = law_kind(scenario.controller.type)
    controllers = [kind.build(scenario, i) for i in range(len(scenario.vessels))]
    resolved = scenario.resolved_vessels()
    truth = [
        VesselParameters(**{name: float(v.fmu.parameters[name]) for name in VesselParameters.__dataclass_fields__})
        for v in resolved
    ]
    initial = np.array([v.initial.values() for v in resolved])
    return FleetSetup(
        laws=tuple(c.law for c in controllers),
        edges=tuple(scenario.edge_indices()),
        vessels=tuple(truth),
        current=np.array((scenario.current.u_c, scenario.current.v_c)),
        eta0=initial[:, :3],
        nu_r0=initial[:, 3:],
        c0=np.array([c.c for c in controllers]),
    )


def test_cosimulation_equals_an_independent_numpy_lockstep_loop(tmp_path) -> None:
    """FMU plants (C, RK4 by the plant layer) + agents + log == plain numpy at the same h."""
    scenario = load_scenario(PAPER_SCENARIO, ["time.duration=60"])
    run_scenario(scenario, run_id="vs-numpy", log_path=tmp_path / "run.mcap", figures=False)
    log = load_run(tmp_path / "run.mcap")
    reference = simulate_sampled(fleet_setup(scenario), 60.0, scenario.time.step, sample_period=0.5)
    every = int(round(0.5 / scenario.time.step))
    for i, vessel_id in enumerate(log.vessel_ids):
        fields = log.vessels[vessel_id]
        pose = np.column_stack([fields[name] for name in ("x", "y", "psi", "u_r", "v_r", "r")])[::every]
        np.testing.assert_allclose(pose[:, :3], reference.eta[:, i], rtol=0, atol=1e-8)
        np.testing.assert_allclose(pose[:, 3:], reference.nu_r[:, i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(fields["gamma"][::every], reference.c[:, i, 0], rtol=0, atol=1e-8)
        np.testing.assert_allclose(fields["nu_c_hat"][::every], reference.c[:, i, 2:4], rtol=0, atol=1e-10)
    np.testing.assert_allclose(log.fleet["V_c"][::every], reference.V_c, rtol=1e-9)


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
    with pytest.raises(Exception, match="not an FMU"):
        run_scenario(scenario, run_id="bad", log_path=log, figures=False)
    assert not log.exists()


def test_agent_record_is_the_laws_evaluation_field_by_field() -> None:
    """The agent packs its record from plain floats in layout order; decoded by field name it
    must be exactly what the law's array API gives at the same plant and controller state."""
    from agents.cpf.law import integrate_controller, lyapunov_V3
    from cosim.run import build_agents, close_agents

    scenario = load_scenario(PAPER_SCENARIO, ["time.duration=1"])
    agents = {agent.vessel_id: agent for agent in build_agents(scenario)}
    truth_current = np.array((scenario.current.u_c, scenario.current.v_c))
    truth_phi_u = np.array(scenario.controller.truth_phi_u.values())
    try:
        for tick in range(3):
            messages = {vessel_id: agent.message(tick) for vessel_id, agent in agents.items()}
            states = {vessel_id: (agent.plant.outputs().copy(), agent.law.c) for vessel_id, agent in agents.items()}
            for vessel_id, agent in agents.items():
                law = agent.law.law
                outputs, c = states[vessel_id]
                xi = [states[j][1][0] / agents[j].law.law.R for j in agent.in_neighbours]
                record = agent.layout.decode(agent.step(tick, {j: messages[j] for j in agent.in_neighbours}))
                ev = law.evaluate(outputs[:3], outputs[3:], c, xi)
                V3 = lyapunov_V3(ev.z1, ev.z2, law.model.M, truth_current - c[2:4], truth_phi_u - c[4:8],
                                 law.gains.Sigma, law.gains.Gamma)
                expected = {
                    "x": outputs[0], "y": outputs[1], "psi": outputs[2],
                    "u_r": outputs[3], "v_r": outputs[4], "r": outputs[5], "tau": ev.tau,
                    "eta_d": ev.eta_d, "z1": ev.z1, "z2": ev.z2, "gamma": c[0], "gamma_dot": c[1],
                    "xi": ev.xi, "zeta": ev.zeta, "mu": ev.mu, "nu_c_hat": c[2:4], "phi_hat": c[4:8],
                    "V3": V3, **{f"rx.{j}": x_j for j, x_j in zip(agent.in_neighbours, xi)},
                }
                assert record.keys() == expected.keys()
                for name, value in expected.items():
                    assert np.array_equal(record[name], value), (tick, vessel_id, name)
                next_c, _ = integrate_controller(law, outputs[:3], outputs[3:], c, xi, scenario.time.step)
                agent.advance(tick)
                assert agent.law.c.tobytes() == next_c.tobytes(), (tick, vessel_id)
        with pytest.raises(ValueError, match=r"record of 1 values does not match its layout of \d+"):
            agents["v1"].layout.pack([0.0])
    finally:
        close_agents(list(agents.values()))
