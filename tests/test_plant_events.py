"""Model-exchange events through the plant: the bouncing ball against its exact solution.

In flight the ball follows a parabola, which RK4 integrates exactly, so every difference from
the exact solution comes from event handling: impacts (state events, z = h) are found at
t1 = sqrt(2 h0 / g), then at intervals 2 e^k v1 / g, with rebound speeds e^k v1; the catch
(a time event at t_catch) freezes h at its exact value there.
"""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

from cosim.plant.plant import open_plant
from cosim.plant.solver import SolverSettings

G, E, H0 = 9.81, 0.7, 1.0
T1 = math.sqrt(2.0 * H0 / G)
V1 = G * T1  # impact speed of the first fall


def impact_times(count: int) -> list[float]:
    times = [T1]
    for k in range(1, count):
        times.append(times[-1] + 2.0 * E**k * V1 / G)
    return times


def exact_state(t: float) -> tuple[float, float]:
    """(h, v) of the uncaught ball at time t, before the impacts pile up."""
    if t < T1:
        return H0 - 0.5 * G * t * t, -G * t
    times = impact_times(60)
    k = max(i for i, ti in enumerate(times) if ti <= t)
    rebound = E ** (k + 1) * V1
    s = t - times[k]
    return rebound * s - 0.5 * G * s * s, rebound - G * s


def bounces_seen(plant, h: float, t_end: float, g: float = G) -> tuple[list[float], list[float], np.ndarray]:
    """Each impact's time and rebound speed, recovered from the state at the end of the macro
    step it fell in (the ball is on a known parabola after it), and the trajectory."""
    times, speeds, rows = [], [], []
    count = plant.get_variable("bounces")
    t = plant.time
    for _k in range(round(t_end / h)):
        hv = plant.step(t, h, ()).copy()
        t = plant.time
        rows.append((t, *hv))
        now = plant.get_variable("bounces")
        if now != count:
            assert now == count + 1, "at most one impact per macro step in these runs"
            height, v = hv
            rebound = math.sqrt(v * v + 2.0 * g * height)
            times.append(t - (rebound - v) / g)
            speeds.append(rebound)
            count = now
    return times, speeds, np.array(rows)


SOLVERS = [SolverSettings(method="rk4"), SolverSettings(method="rk4", substeps=3), SolverSettings(method="cvode", rtol=1e-12)]
SOLVER_IDS = ["rk4", "rk4x3", "cvode"]
TOLERANCE = {"rk4": 2e-10, "cvode": 1e-7}


@pytest.mark.parametrize("solver", SOLVERS, ids=SOLVER_IDS)
def test_impacts_at_the_exact_times_and_speeds(ball_fmu, solver):
    with open_plant(ball_fmu, inputs=(), outputs=("h", "v"), solver=solver) as plant:
        times, speeds, rows = bounces_seen(plant, 0.01, 2.0)
        assert plant.get_variable("bounces") == len(times) == 4
    tol = TOLERANCE[solver.method]
    np.testing.assert_allclose(times, impact_times(4), rtol=0, atol=tol)
    np.testing.assert_allclose(speeds, [E ** (k + 1) * V1 for k in range(4)], rtol=0, atol=tol)
    heights = [s * s / (2 * G) for s in speeds]  # apex heights e^(2k) h0
    np.testing.assert_allclose(heights, [E ** (2 * (k + 1)) * H0 for k in range(4)], rtol=0, atol=tol)
    exact = np.array([exact_state(t) for t in rows[:, 0]])
    np.testing.assert_allclose(rows[:, 1:], exact, rtol=0, atol=tol)


@pytest.mark.parametrize("solver", SOLVERS, ids=SOLVER_IDS)
def test_macro_step_size_does_not_change_the_impacts(ball_fmu, solver):
    seen = []
    for h in (0.01, 0.05, 0.125):
        with open_plant(ball_fmu, inputs=(), outputs=("h", "v"), solver=solver) as plant:
            times, _, rows = bounces_seen(plant, h, 1.75)
            seen.append(times)
            assert rows[-1, 0] == pytest.approx(1.75)
            final = rows[-1, 1:]
            np.testing.assert_allclose(final, exact_state(1.75), rtol=0, atol=TOLERANCE[solver.method])
    assert [len(s) for s in seen] == [3, 3, 3]
    np.testing.assert_allclose(seen[1], seen[0], rtol=0, atol=TOLERANCE[solver.method])
    np.testing.assert_allclose(seen[2], seen[0], rtol=0, atol=TOLERANCE[solver.method])


@pytest.mark.parametrize("solver", SOLVERS, ids=SOLVER_IDS)
@pytest.mark.parametrize("h", [0.1, 0.07])
def test_the_catch_lands_exactly_even_mid_step(ball_fmu, solver, h):
    t_catch = 1.234  # not on either step grid: the sub-step is cut there
    with open_plant(ball_fmu, inputs=(), outputs=("h", "v"), solver=solver,
                    parameters={"t_catch": t_catch}) as plant:
        _, _, rows = bounces_seen(plant, h, 2.5)
        assert plant.get_variable("bounces") == 2
    caught_height, _ = exact_state(t_catch)
    after = rows[rows[:, 0] > t_catch]
    before = rows[rows[:, 0] < t_catch]
    tol = TOLERANCE[solver.method]
    np.testing.assert_allclose(after[:, 1], caught_height, rtol=0, atol=tol)
    np.testing.assert_array_equal(after[:, 1], after[0, 1])  # held still: derivatives are 0
    np.testing.assert_array_equal(after[:, 2], 0.0)
    assert abs(before[-1, 1] - caught_height) > 1e-3  # it was moving right up to the catch


def test_start_values_change_the_drop(ball_fmu):
    h0 = 2.0
    with open_plant(ball_fmu, inputs=(), outputs=("h", "v"), start_values={"h": h0},
                    parameters={"g": 3.0}) as plant:
        times, _, _ = bounces_seen(plant, 0.05, 1.5, g=3.0)
    assert times[0] == pytest.approx(math.sqrt(2 * h0 / 3.0), abs=1e-9)


def needing_completed_step(fmu, fmi_version: int, target):
    """A copy of ``fmu`` whose description says it needs completedIntegratorStep."""
    declared = {2: ('completedIntegratorStepNotNeeded="true"', 'completedIntegratorStepNotNeeded="false"'),
                3: ('needsCompletedIntegratorStep="false"', 'needsCompletedIntegratorStep="true"')}[fmi_version]
    with zipfile.ZipFile(fmu) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            content = old.read(name)
            if name == "modelDescription.xml":
                assert declared[0].encode() in content
                content = content.replace(declared[0].encode(), declared[1].encode())
            new.writestr(name, content)
    return target


def test_completed_integrator_step_is_called_when_the_fmu_needs_it(ball_fmu, vessel_fmu, fmi_version, tmp_path):
    """Both FMUs declare the call unneeded; declaring it needed must not change a bit, on the
    event path (ball) nor on the plain path (vessel)."""
    runs = []
    for path in (ball_fmu, needing_completed_step(ball_fmu, fmi_version, tmp_path / "ball.fmu")):
        with open_plant(path, inputs=(), outputs=("h", "v"), parameters={"t_catch": 1.234}) as plant:
            runs.append(bounces_seen(plant, 0.1, 2.0)[2])
    assert runs[0].tobytes() == runs[1].tobytes()
    runs = []
    for path in (vessel_fmu, needing_completed_step(vessel_fmu, fmi_version, tmp_path / "vessel.fmu")):
        with open_plant(path, inputs=("tau_u", "tau_r"), outputs=("x", "y", "psi")) as plant:
            runs.append(np.array([plant.step(k * 0.1, 0.1, (300.0, 20.0)).copy() for k in range(100)]))
    assert runs[0].tobytes() == runs[1].tobytes()
