"""`cosim fmu simulate`: one FMU alone through the plant layer, checked against exact solutions.

The bouncing ball (fmus/bouncing_ball: h' = v, v' = -g, an impact where h falls through 0
turning v into -e v) has a closed-form solution: impacts at t_1 = sqrt(2 h0 / g) with speed
v_1 = g t_1, then t_{k+1} = t_k + 2 e^k v_1 / g with rebound speed e^k v_1, a parabola between.

How close each method must come, and why:

- rk4: RK4 is exact on a parabola (degree 2 <= 4), so only rounding (~1e-15 per step) and event
  location add error. The plant takes an impact at the right end of a bracket at most
  tau = event_tolerance (1e-12 s) past the crossing. An impact taken delta late launches the ball
  e g delta too fast, which lengthens every later flight: the impact times after it move by at
  most delta (1 + 2e + 2e^2 + ...) = delta (1 + e) / (1 - e). With K impacts in the window the
  trajectory is the exact one shifted by at most s = K tau (1 + e) / (1 - e) in time, so h is off
  by at most v_max s and v by at most g s (plus the launch speed error, smaller); we allow twice
  that, plus 1e-12 of rounding.
- cvode: the plant restarts CVode at every macro step, at order 1, whose local error on a
  parabola is held to the tolerance weight rtol (1 + |y|) (fmpy sets atol = rtol x nominal,
  nominal 1). The N restarts add up: |dh| <~ c N rtol (1 + h0); c is about 2 here, we allow 5.
  An error dh at an impact of speed V moves the impact by dh / V, so v, which jumps by (1 + e) V
  there, is off by up to (1 + e) g dh / V: the slowest impact in the window bounds it.
"""

from __future__ import annotations

import csv
import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.fmu.build import platform_folder
from cosim.plant.solver import SolverSettings

TAU = SolverSettings().event_tolerance
RTOL = SolverSettings().rtol  # cvode's tolerance when neither --rtol nor the FMU says


def impacts(g: float, e: float, h0: float, until: float) -> tuple[list[float], list[float]]:
    """Impact times up to ``until`` and the impact speed of each."""
    v1 = math.sqrt(2.0 * g * h0)
    times, speeds = [v1 / g], [v1]
    while True:
        rebound = e * speeds[-1]
        following = times[-1] + 2.0 * rebound / g
        if following > until:
            return times, speeds
        times.append(following)
        speeds.append(rebound)


def exact(t: float, g: float, e: float, h0: float) -> tuple[float, float, int]:
    """(h, v, bounces) of the ball at time t."""
    times, speeds = impacts(g, e, h0, t)
    if t < times[0]:
        return h0 - 0.5 * g * t * t, -g * t, 0
    k = max(i for i, ti in enumerate(times) if ti <= t)
    rebound, s = e * speeds[k], t - times[k]
    return rebound * s - 0.5 * g * s * s, rebound - g * s, k + 1


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(cell) for cell in row] for row in rows[1:]])


G, E, H0 = 9.81, 0.8, 2.0  # g as the FMU declares it; e and h0 given with --set
STOP, STEP = 3.0, 0.01


@pytest.mark.parametrize("method", ["rk4", "cvode"])
def test_the_bouncing_ball_csv_is_the_exact_solution(ball_fmu, method, tmp_path, capsys):
    out = tmp_path / "ball.csv"
    assert main(["fmu", "simulate", str(ball_fmu), "--method", method, "--stop", str(STOP), "--step", str(STEP),
                 "--set", f"e={E}", "--set", f"h={H0}", "--out", str(out)]) == 0
    assert capsys.readouterr().out == f"{out}: 301 rows of time, h, v, bounces\n"
    header, rows = read_csv(out)
    assert header == ["time", "h", "v", "bounces"]
    n = round(STOP / STEP)
    np.testing.assert_allclose(rows[:, 0], np.arange(n + 1) * STEP, rtol=0, atol=1e-12)
    assert rows[-1, 0] == STOP

    times, speeds = impacts(G, E, H0, STOP)
    assert len(times) == 3
    # no impact so close to a row's time that the two solutions could lie on either side of it
    assert min(abs(t - k * STEP) for t in times for k in range(n + 1)) > 1e-4
    expected = np.array([exact(t, G, E, H0) for t in rows[:, 0]])
    np.testing.assert_array_equal(rows[:, 3], expected[:, 2])  # every impact, each in its step

    if method == "rk4":
        shift = len(times) * TAU * (1 + E) / (1 - E)
        tol_h, tol_v = 2 * speeds[0] * shift + 1e-12, 2 * G * shift + 1e-12
    else:
        tol_h = 5 * n * RTOL * (1 + H0)
        tol_v = (1 + E) * G / min(speeds) * tol_h
    np.testing.assert_allclose(rows[:, 1], expected[:, 0], rtol=0, atol=tol_h)
    np.testing.assert_allclose(rows[:, 2], expected[:, 1], rtol=0, atol=tol_v)


def test_defaults_are_one_second_in_500_steps_and_a_short_table(ball_fmu, capsys):
    assert main(["fmu", "simulate", str(ball_fmu)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{ball_fmu}: rk4, 500 steps of 0.002 s from t=0 to 1 s"
    assert lines[1].split() == ["time", "h", "v", "bounces"]
    shown = [[float(cell) for cell in line.split()] for line in lines[2:-1]]
    assert [row[0] for row in shown] == pytest.approx([k / 10 for k in range(11)], abs=1e-12)
    for t, h, v, bounces in shown:  # 6 significant digits of the default ball (e = 0.7, h0 = 1)
        h_exact, v_exact, bounces_exact = exact(t, G, 0.7, 1.0)
        assert h == pytest.approx(h_exact, rel=1e-5, abs=1e-5)
        assert v == pytest.approx(v_exact, rel=1e-5, abs=1e-5)
        assert bounces == bounces_exact
    assert lines[-1] == "(11 of 501 rows; --out FILE.csv writes them all)"


def with_default_experiment(fmu: Path, target: Path, attributes: str) -> Path:
    """A copy of ``fmu`` whose modelDescription.xml states a DefaultExperiment."""
    with zipfile.ZipFile(fmu) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            content = old.read(name)
            if name == "modelDescription.xml":
                text = content.decode()
                # the schema's place for it: after LogCategories, before ModelVariables
                text = text.replace("<ModelVariables>", f"<DefaultExperiment {attributes} />\n  <ModelVariables>", 1)
                content = text.encode()
            new.writestr(name, content)
    return target


def test_the_default_experiment_gives_stop_and_step_and_a_stop_off_the_grid_ends_the_last_step(
        ball_fmu, tmp_path, capsys):
    fmu = with_default_experiment(ball_fmu, tmp_path / "experiment.fmu", 'startTime="0" stopTime="1.5" stepSize="0.05"')
    out = tmp_path / "experiment.csv"
    assert main(["fmu", "simulate", str(fmu), "--out", str(out)]) == 0
    _, rows = read_csv(out)
    np.testing.assert_allclose(rows[:, 0], np.arange(31) * 0.05, rtol=0, atol=1e-12)

    assert main(["fmu", "simulate", str(fmu), "--stop", "0.125", "--out", str(out)]) == 0
    _, rows = read_csv(out)
    assert list(rows[:, 0]) == pytest.approx([0.0, 0.05, 0.1, 0.125], abs=1e-15)
    expected = np.array([exact(t, G, 0.7, 1.0)[:2] for t in rows[:, 0]])
    np.testing.assert_allclose(rows[:, 1:3], expected, rtol=0, atol=1e-12)
    capsys.readouterr()


def surge_from_rest(t: np.ndarray, tau: float, m: float, d1: float, d2: float) -> tuple[np.ndarray, np.ndarray]:
    """u(t) and its integral for m u' = tau + d1 u + d2 |u| u from u(0) = 0 with tau > 0 (so u >= 0):
    a Riccati equation, m u' = d2 (u - U)(u - W) with roots U > 0 > W, solved in closed form."""
    U, W = sorted(np.roots([d2, d1, tau]).real, reverse=True)
    k = d2 * (W - U) / m  # > 0
    rho = (U / W) * np.exp(-k * t)  # (u - U) / (u - W), negative
    u = (U - rho * W) / (1 - rho)
    distance = U * t + (m / -d2) * np.log((1 - rho) / (1 - U / W))
    return u, distance


def test_held_inputs_and_parameters_by_name_through_cs_and_rk4(vessel_fmu, tmp_path, capsys):
    """The vessel pushed straight ahead in a current: surge obeys a Riccati equation with a closed
    form, sway and yaw stay zero. Co-simulation steps the FMU's own RK4 at its cs_max_step, model
    exchange the plant's RK4 at h = 0.01 s: both have a global error of order (h / T)^4 with
    time constant T = m / (d2 (W - U)) = 4.4 s here, i.e. ~1e-11 m/s on u."""
    tau_u, u_c = 100.0, 0.3
    runs = {}
    for method in ("cs", "rk4"):
        out = tmp_path / f"{method}.csv"
        assert main(["fmu", "simulate", str(vessel_fmu), "--method", method, "--stop", "20", "--step", "0.01",
                     "--set", f"tau_u={tau_u}", "--set", f"u_c={u_c}", "--set", "v_c=0", "--out", str(out)]) == 0
        header, runs[method] = read_csv(out)
        assert header == ["time", "x", "y", "psi", "u_r", "v_r", "r", "u", "v"]
    capsys.readouterr()
    rows = runs["cs"]
    u, distance = surge_from_rest(rows[:, 0], tau_u, m=421.8, d1=-0.5, d2=-23.1)
    np.testing.assert_allclose(rows[:, 4], u, rtol=0, atol=1e-9)  # u_r
    np.testing.assert_allclose(rows[:, 1], distance + u_c * rows[:, 0], rtol=0, atol=1e-8)  # x: relative + current
    np.testing.assert_array_equal(rows[:, [2, 3, 5, 6]], 0.0)  # y, psi, v_r, r
    np.testing.assert_allclose(rows[:, 7], u + u_c, rtol=0, atol=1e-9)  # u over ground
    np.testing.assert_allclose(runs["rk4"], rows, rtol=0, atol=1e-12)


def fails(capsys, *argv: str) -> str:
    assert main(["fmu", "simulate", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.splitlines()
    return line


def test_mistakes_are_one_line_errors(ball_fmu, vessel_fmu, fmi_version, tmp_path, capsys):
    text = tmp_path / "text.fmu"
    text.write_text("not an FMU")
    assert fails(capsys, str(text)) == (
        f"cosim: error: {text}: not an FMU (expected a zip archive containing modelDescription.xml)")
    assert fails(capsys, str(tmp_path / "absent.fmu")) == f"cosim: error: {tmp_path / 'absent.fmu'}: no such file"
    assert fails(capsys, str(ball_fmu), "--method", "cs") == (
        f"cosim: error: {ball_fmu}: has no CoSimulation interface (it has ModelExchange); "
        "use --method rk4 or --method cvode")
    assert fails(capsys, str(ball_fmu), "--set", "ee=0.5") == (
        f"cosim: error: {ball_fmu}: no variable named 'ee' (did you mean 'e'?), given with --set")
    assert fails(capsys, str(ball_fmu), "--set", "e=springy") == "cosim: error: --set e=springy: 'springy' is not a number"
    assert fails(capsys, str(ball_fmu), "--set", "e") == "cosim: error: --set e: expected NAME=VALUE"
    assert fails(capsys, str(ball_fmu), "--set", "der(h)=1") == (
        f"cosim: error: {ball_fmu}: variable 'der(h)' takes no start value (causality 'local', initial 'calculated')")
    assert fails(capsys, str(ball_fmu), "--stop", "-1") == "cosim: error: --stop -1: must come after the start time 0"
    assert fails(capsys, str(vessel_fmu), "--step", "0") == "cosim: error: --step 0: must be a positive number"
    garbage = tmp_path / "garbage.fmu"
    with zipfile.ZipFile(ball_fmu) as old, zipfile.ZipFile(garbage, "w") as new:
        for name in old.namelist():
            new.writestr(name, b"garbage" if name.startswith("binaries/") else old.read(name))
    line = fails(capsys, str(garbage))
    assert re.fullmatch(rf"cosim: error: {re.escape(str(garbage))}: cannot load its binary: .*"
                        rf"binaries/{platform_folder(fmi_version)}/bouncing_ball\.so.*", line)
    assert "cosim-fmu-" not in line  # not the throw-away folder it was unpacked into

