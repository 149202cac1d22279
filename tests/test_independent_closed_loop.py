"""The co-simulated paper example against the independent matrix-form implementation of
docs/cpf-law.md (tests/cpf_independent.py), and that implementation against `CPFLaw`.

The loop takes every number from the scenario object and the plant's truth from the vessel
FMU's own description; from the log it reads only the initial controller state (an input:
the drawn initial estimates).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cosim.config.loading import load_scenario
from cosim.log.reader import load_run
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO
from cpf_independent import CirclePath, Controller, Plant, instant, sampled_loop

VESSEL_MODEL = Path(__file__).resolve().parent.parent / "fmus" / "vessel3dof" / "model.json"


def fmu_parameters(overrides: dict[str, float]) -> dict[str, float]:
    """The vessel FMU's parameter start values, with the scenario's settings applied over them."""
    variables = json.loads(VESSEL_MODEL.read_text())["variables"]
    start = {v["name"]: float(v["start"]) for v in variables if v.get("causality") == "parameter"}
    return {**start, **{name: float(value) for name, value in overrides.items()}}


def diagonal(value: float | tuple[float, ...], size: int) -> np.ndarray:
    """A gain given as a scalar (value * I) or as its diagonal, as a matrix."""
    return np.diag(np.broadcast_to(np.asarray(value, dtype=float), (size,)))


def per_vessel(value: float | tuple[float, ...], i: int) -> float:
    """e_i, b_i or d_i from a scalar (same for all) or a per-vessel tuple."""
    return float(value) if np.ndim(value) == 0 else float(value[i])


def controllers_of(scenario) -> list[Controller]:
    spec = scenario.controller
    g, m = spec.gains, spec.model
    M = np.diag((m.m_u, m.m_v, m.I_r))
    result = []
    for i, vessel in enumerate(scenario.vessels):
        path = vessel.path
        assert path.type == "circle" and path.direction == "ccw", "the independent loop knows ccw circles only"
        result.append(Controller(
            path=CirclePath(float(path.radius), tuple(map(float, path.center)), float(path.start_angle)),
            R=float(vessel.R), K1=diagonal(g.K1, 3), K2=diagonal(g.K2, 3), Sigma=diagonal(g.Sigma, 3),
            Gamma=diagonal(g.Gamma, 4), e=per_vessel(g.E, i), b=per_vessel(g.B, i), d=per_vessel(g.D, i),
            v_L=float(spec.v_L), M=M, phi_k=np.array((m.X_u, m.N_r)),
        ))
    return result


def neighbour_lists(scenario) -> list[list[int]]:
    index = {vessel.id: i for i, vessel in enumerate(scenario.vessels)}
    adjacent: list[set[int]] = [set() for _ in scenario.vessels]
    for a, b in scenario.graph.edges:
        adjacent[index[a]].add(index[b])
        adjacent[index[b]].add(index[a])
    return [sorted(ns) for ns in adjacent]


def test_cosimulation_equals_the_independent_matrix_form_loop(tmp_path) -> None:
    """FMU plants + agents + log == docs/cpf-law.md in numpy, tick by tick, to rounding."""
    compare_with_the_independent_loop(load_scenario(PAPER_SCENARIO, ["time.duration=60"]), tmp_path)


def test_control_sub_steps_equal_the_independent_matrix_form_loop(tmp_path) -> None:
    """Multirate (docs/cpf-law.md, "Control sub-steps"): five law and plant steps per exchange,
    neighbours' xi_j held and moved on by the own progress, records at the exchanges, == the
    same written in numpy, tick by tick, to rounding."""
    scenario = load_scenario(PAPER_SCENARIO, ["time.duration=20", "time.control_step=0.02"])
    assert scenario.time.sub_steps == 5
    compare_with_the_independent_loop(scenario, tmp_path)


def compare_with_the_independent_loop(scenario, tmp_path) -> None:
    run_scenario(scenario, run_id="independent", log_path=tmp_path / "run.mcap", figures=False)
    log = load_run(tmp_path / "run.mcap")
    ids = [vessel.id for vessel in scenario.vessels]
    assert log.vessel_ids == ids

    h = scenario.time.step
    ticks = round(scenario.time.duration / h)
    initial = [vessel.initial for vessel in scenario.vessels]
    first = [log.vessels[v] for v in ids]
    loop = sampled_loop(
        controllers_of(scenario),
        [Plant.from_parameters(fmu_parameters(vessel.fmu.parameters or {})) for vessel in scenario.vessels],
        neighbour_lists(scenario),
        current=np.array((scenario.current.u_c, scenario.current.v_c)),
        eta0=np.array([(s.x, s.y, s.psi) for s in initial]),
        nu_r0=np.array([(s.u_r, s.v_r, s.r) for s in initial]),
        c0=np.array([(f["gamma"][0], f["gamma_dot"][0], *f["nu_c_hat"][0], *f["phi_hat"][0]) for f in first]),
        h=h,
        ticks=ticks,
        sub_steps=scenario.time.sub_steps,
    )

    np.testing.assert_allclose(log.t, loop.t, rtol=0, atol=1e-9)
    for i, vessel_id in enumerate(ids):
        f = log.vessels[vessel_id]
        eta = np.column_stack([f[name] for name in ("x", "y", "psi")])
        nu_r = np.column_stack([f[name] for name in ("u_r", "v_r", "r")])
        np.testing.assert_allclose(eta, loop.eta[:, i], rtol=0, atol=1e-8, err_msg=vessel_id)
        np.testing.assert_allclose(nu_r, loop.nu_r[:, i], rtol=0, atol=1e-9, err_msg=vessel_id)
        np.testing.assert_allclose(f["gamma"], loop.c[:, i, 0], rtol=0, atol=1e-8, err_msg=vessel_id)
        np.testing.assert_allclose(f["gamma_dot"], loop.c[:, i, 1], rtol=0, atol=1e-9, err_msg=vessel_id)
        np.testing.assert_allclose(f["nu_c_hat"], loop.c[:, i, 2:4], rtol=0, atol=1e-10, err_msg=vessel_id)
        np.testing.assert_allclose(f["phi_hat"], loop.c[:, i, 4:], rtol=1e-10, atol=0, err_msg=vessel_id)
        np.testing.assert_allclose(f["eta_d"], loop.eta_d[:, i], rtol=0, atol=1e-8, err_msg=vessel_id)
        for name in ("z1", "z2", "mu", "zeta", "xi"):
            np.testing.assert_allclose(f[name], getattr(loop, name)[:, i], rtol=0, atol=1e-8,
                                       err_msg=f"{vessel_id} {name}")
        np.testing.assert_allclose(f["tau"], loop.tau[:, i], rtol=0, atol=1e-8, err_msg=vessel_id)
        np.testing.assert_allclose(f["V3"], loop.V3[:, i], rtol=1e-9, atol=0, err_msg=vessel_id)
    np.testing.assert_allclose(log.fleet["V_c"], loop.V_c, rtol=1e-9, atol=0)


def test_instant_equals_CpfLaw_terms_at_random_states() -> None:
    """The matrix form and the hand-expanded law agree at arbitrary states and gains."""
    from agents.cpf.law import CpfGains, CpfLaw
    from agents.cpf.model import NominalModel
    from agents.paths import Circle

    rng = np.random.default_rng(2024)
    for _ in range(20):
        radius, center, a0 = rng.uniform(5, 60), rng.uniform(-20, 20, 2), rng.uniform(-math.pi, math.pi)
        K1, K2, Gamma = rng.uniform(0.02, 0.5, 3), rng.uniform(50, 300, 3), rng.uniform(10, 200, 4)
        Sigma = np.array((*rng.uniform(1e-3, 1e-1, 2), 0.0))
        e, b, d, v_L, R = rng.uniform(0.05, 1), rng.uniform(0.5, 2), rng.uniform(0.005, 0.1), rng.uniform(0.2, 1), \
            rng.uniform(0.5, 2)
        m = rng.uniform(300, 1200, 3)
        phi_k = rng.uniform(-1, -0.1, 2)
        law = CpfLaw(Circle(radius, center=tuple(center), start_angle=a0), R,
                     CpfGains(K1, K2, Sigma, Gamma, e, b, d, v_L), NominalModel(*m, *phi_k))
        mine = Controller(CirclePath(radius, tuple(center), a0), R, np.diag(K1), np.diag(K2), np.diag(Sigma),
                          np.diag(Gamma), e, b, d, v_L, np.diag(m), phi_k)

        gamma = rng.uniform(-50, 300)
        eta_d = mine.path.at(gamma)[0]
        eta = eta_d + np.array((*rng.uniform(-8, 8, 2), rng.uniform(-3, 3) + 2 * math.pi * rng.integers(-3, 4)))
        nu_r = np.array((rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3)))
        c = np.concatenate(((gamma, R * v_L + rng.normal(0, 0.3)), rng.uniform(-1.5, 1.5, 2),
                            rng.uniform(-2000, 200, 4)))
        neighbour_xi = rng.uniform(-50, 250, rng.integers(0, 4))

        theirs = law.terms([*eta, *nu_r], c.tolist(), neighbour_xi.tolist())
        ours = instant(mine, eta, nu_r, c, neighbour_xi, np.zeros(2), np.zeros(4))
        for name in ("tau", "c_dot", "z1", "z2", "mu"):
            expected = np.asarray(getattr(theirs, name))
            np.testing.assert_allclose(getattr(ours, name), expected, rtol=1e-9,
                                       atol=1e-12 * np.abs(expected).max(), err_msg=name)
        assert ours.xi == pytest.approx(theirs.xi, rel=1e-15)
        assert ours.zeta == pytest.approx(theirs.zeta, rel=1e-12, abs=1e-15)
