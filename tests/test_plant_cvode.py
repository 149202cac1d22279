"""CVode keeps its state across macro steps: accuracy that does not collapse as steps shrink.

The Van der Pol FMU (fmus/van_der_pol, mu = 1, x(0) = (2, 0)) stepped through the plant is
compared at every macro step with scipy's DOP853 at rtol = atol = 1e-12 over 10 s: one and a
half periods, the fast phases included. Restarting CVode on every macro step (order 1 and a
tiny first step each time) put it 1.1e-4 off at h = 0.01 and 1.9e-5 at h = 0.1; fmpy's own
CVode run (simulate_fmu, which never restarts, atol = rtol) is 2.6e-6 / 3.2e-6 off at rtol 1e-8;
ours, with atol = rtol / 100, is within 1e-6 at both macro steps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_plant_vessel import Vessel

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.fmu.build import ensure_fmu
from cosim.plant.plant import open_plant
from cosim.plant.solver import SolverSettings

HORIZON = 10.0


def van_der_pol(t: float, y: np.ndarray, mu: float = 1.0) -> list[float]:
    return [y[1], mu * (1.0 - y[0] ** 2) * y[1] - y[0]]


def run_van_der_pol(
    fmi_version: int, h: float, rtol: float, atol: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    fmu = ensure_fmu("van_der_pol", fmi_version)
    solver = SolverSettings(method="cvode", rtol=rtol, atol=atol)
    with open_plant(fmu, inputs=(), outputs=("x0", "x1"), solver=solver) as plant:
        times, rows = [], []
        for _ in range(round(HORIZON / h)):
            rows.append(plant.step(plant.time, h, ()).copy())
            times.append(plant.time)
    return np.array(times), np.array(rows)


def error_of(times: np.ndarray, rows: np.ndarray) -> float:
    reference = solve_ivp(van_der_pol, (0.0, times[-1]), [2.0, 0.0], method="DOP853",
                          rtol=1e-12, atol=1e-12, t_eval=times)
    return float(np.max(np.abs(rows - reference.y.T)))


# measured (FMI 2): 1.3e-7 (h 0.01) and 5.3e-7 (h 0.1) at rtol 1e-8
@pytest.mark.parametrize("h", [0.01, 0.1])
def test_van_der_pol_is_within_1e_6_at_small_and_large_macro_steps(fmi_version, h):
    times, rows = run_van_der_pol(fmi_version, h, 1e-8)
    assert times[-1] == pytest.approx(HORIZON, abs=1e-9)
    assert error_of(times, rows) < 1e-6


def test_atol_equal_to_rtol_is_looser_where_states_cross_zero():
    """fmpy's own choice, atol = rtol, is what the default rtol / 100 improves on at h = 0.1."""
    loose_times, loose_rows = run_van_der_pol(2, 0.1, 1e-8, atol=1e-8)
    default_times, default_rows = run_van_der_pol(2, 0.1, 1e-8)
    assert error_of(loose_times, loose_rows) > 2.0 * error_of(default_times, default_rows)


def test_shrinking_the_macro_step_does_not_cost_accuracy():
    errors = {h: error_of(*run_van_der_pol(2, h, 1e-8)) for h in (0.01, 0.1)}
    assert errors[0.01] <= errors[0.1]


def test_the_same_steps_give_the_same_bits(fmi_version):
    assert run_van_der_pol(fmi_version, 0.05, 1e-8)[1].tobytes() == run_van_der_pol(fmi_version, 0.05, 1e-8)[1].tobytes()


def test_a_change_of_the_held_inputs_restarts_the_solver(vessel_fmu):
    """The vessel under thrust held for 2 s at a time, stepped at h = 0.1 s: the right-hand side
    jumps where the inputs change and is smooth in between. Reference: DOP853 started afresh
    at every change, from where the last segment ended."""
    vessel, h, hold, segments = Vessel(), 0.1, 20, 15

    def tau(segment: int) -> np.ndarray:
        return np.array([300.0 + 200.0 * math.sin(segment), 60.0 * math.cos(1.3 * segment), 25.0 * math.sin(0.7 * segment)])

    with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface="me",
                    solver=SolverSettings(method="cvode", rtol=1e-10)) as plant:
        got = []
        for segment in range(segments):
            for _ in range(hold):
                got.append(plant.step(plant.time, h, tau(segment)).copy())
            got_end_time = plant.time
    expected, state, t = [], np.zeros(6), 0.0
    for segment in range(segments):
        times = t + h * np.arange(1, hold + 1)
        held = tau(segment)
        sol = solve_ivp(lambda _, s, f=held: vessel.rhs(s, f), (t, times[-1]), state,
                        method="DOP853", rtol=1e-12, atol=1e-12, t_eval=times)
        expected.extend(sol.y.T)
        state, t = sol.y[:, -1], times[-1]
    assert got_end_time == pytest.approx(t, abs=1e-9)
    np.testing.assert_allclose(np.array(got), np.array(expected), rtol=0, atol=1e-6)
