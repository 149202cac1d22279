"""The Otter USV FMU (fmus/otter, packaged with pythonfmu) against an independent integration of
Fossen's 3-DOF equations written here, its NED and degree conventions, and its builder."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from cosim.errors import FmuError
from cosim.fmu import python_models
from cosim.fmu.python_models import DIGEST_MEMBER, build_python_fmu, digest_of, ensure_python_fmu, source_digest
from cosim.plant.plant import open_plant

INPUTS = ("X_cmd", "Y_cmd", "N_cmd")
OUTPUTS = ("north", "east", "heading_deg")
H = 0.1  # s, the macro (communication) step
DURATION = 60.0

# Fossen's Otter, as the brief states it: M = M_RB + M_A and the linear damping D.
M = np.array([[85.5, 0.0, 0.0], [0.0, 162.5, 12.25], [0.0, 12.25, 42.65]])
D = np.diag([77.55, 162.5, 42.65])

Inputs = Callable[[float], tuple[float, float, float]]


@pytest.fixture(scope="module")
def otter() -> Path:
    return ensure_python_fmu("otter")


# ---- the independent model: matrices, not the FMU's expanded sums ----------------------------


def coriolis(nu: np.ndarray) -> np.ndarray:
    """C(nu) = C_RB + C_A of the 3-DOF M above (skew-symmetric)."""
    u, v, r = nu
    a = M[1, 1] * v + M[1, 2] * r
    return np.array([[0.0, 0.0, -a], [0.0, 0.0, M[0, 0] * u], [a, -M[0, 0] * u, 0.0]])


def rotation(psi: float) -> np.ndarray:
    """Body to NED: x north, y east, psi clockwise from north seen from above (z down)."""
    return np.array([[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])


def reference(inputs: Inputs, pose0_deg: tuple[float, float, float], current: tuple[float, float],
              duration: float = DURATION) -> np.ndarray:
    """(north, east, heading_deg) at every macro step, tau held over each step (as the FMU
    receives it), the hull starting at rest relative to the water; DOP853 at 1e-12."""
    nu_c = np.array([current[0], current[1], 0.0])

    def rates(_t: float, y: np.ndarray, tau: np.ndarray) -> np.ndarray:
        eta, nu_r = y[:3], y[3:]
        eta_dot = rotation(eta[2]) @ nu_r + nu_c
        nu_r_dot = np.linalg.solve(M, tau - coriolis(nu_r) @ nu_r - D @ nu_r)
        return np.concatenate([eta_dot, nu_r_dot])

    y = np.array([pose0_deg[0], pose0_deg[1], math.radians(pose0_deg[2]), 0.0, 0.0, 0.0])
    rows = [y[:3].copy()]
    for k in range(round(duration / H)):
        tau = np.array(inputs(k * H), dtype=float)
        y = solve_ivp(rates, (k * H, (k + 1) * H), y, method="DOP853", rtol=1e-12, atol=1e-12, args=(tau,)).y[:, -1]
        rows.append(y[:3].copy())
    out = np.array(rows)
    out[:, 2] = np.degrees(out[:, 2])
    return out


def simulate(fmu: Path, inputs: Inputs, pose0_deg: tuple[float, float, float], current: tuple[float, float],
             duration: float = DURATION, max_step: float | None = None) -> np.ndarray:
    """The FMU through the project's plant layer, ports named by the FMU's own variables."""
    parameters = {"north0": pose0_deg[0], "east0": pose0_deg[1], "heading0_deg": pose0_deg[2],
                  "current_north": current[0], "current_east": current[1]}
    if max_step is not None:
        parameters["max_step"] = max_step
    with open_plant(fmu, inputs=INPUTS, outputs=OUTPUTS, interface="cs", parameters=parameters,
                    instance_name="otter") as plant:
        rows = [plant.outputs().copy()]
        for k in range(round(duration / H)):
            rows.append(plant.step(k * H, H, inputs(k * H)).copy())
    return np.array(rows)


def manoeuvre(t: float) -> tuple[float, float, float]:
    """Thrust with a varying sway push and a yaw moment that reverses: turns both ways."""
    return (60.0 + 30.0 * math.sin(0.15 * t), 8.0 * math.cos(0.3 * t), 6.0 * math.sin(0.1 * t) + (2.0 if t < 30 else -5.0))


# ---- behaviour ------------------------------------------------------------------------------


def test_otter_follows_the_equations_to_the_accuracy_of_its_rk4(otter: Path) -> None:
    """60 s of a fixed input sequence in a current, against DOP853 at 1e-12 of the same equations.

    The FMU's only error is its RK4 truncation, global error ~ C max_step^4: halving max_step must
    divide the deviation by ~16 (so it is that, and not a modelling difference). One RK4 step per
    0.1 s deviates by ~9e-7 m and ~8e-6 deg here, so the default 0.01 s (10 sub-steps) must be
    within 1e-4 of that: 1e-10 m and 1e-9 deg (measured 8e-11 m, 7e-10 deg, on a 51 m path
    turning through 550 deg; the reference is good to ~5e-12 m)."""
    pose0, current = (5.0, -3.0, 30.0), (0.3, -0.2)
    expected = reference(manoeuvre, pose0, current)
    assert np.ptp(expected[:, 2]) > 500.0 and np.sum(np.hypot(*np.diff(expected[:, :2], axis=0).T)) > 50.0
    errors = {}
    for max_step in (0.02, 0.01, 0.005):  # 5, 10 and 20 sub-steps of each 0.1 s
        got = simulate(otter, manoeuvre, pose0, current, max_step=max_step)
        errors[max_step] = np.abs(got - expected).max(axis=0)
    assert np.all(errors[0.01] < [1e-10, 1e-10, 1e-9]), errors[0.01]
    for coarse, fine in ((0.02, 0.01), (0.01, 0.005)):
        ratio = errors[coarse] / errors[fine]
        assert np.all((ratio > 12.0) & (ratio < 20.0)), (coarse, fine, ratio)  # fourth order: 2^4 = 16
    default = simulate(otter, manoeuvre, pose0, current)
    assert default.tobytes() == simulate(otter, manoeuvre, pose0, current, max_step=0.01).tobytes()


def test_positive_yaw_moment_turns_the_heading_clockwise_in_degrees(otter: Path) -> None:
    for moment, sign in ((10.0, 1.0), (-10.0, -1.0)):
        got = simulate(otter, lambda t, n=moment: (0.0, 0.0, n), (0.0, 0.0, 30.0), (0.0, 0.0), duration=10.0)
        steps = np.diff(got[:, 2])
        assert np.all(sign * steps > 0.0)  # heading_deg grows for N_cmd > 0 (bow to starboard)
        # steady yaw rate N / D33 (surge and sway are second order here), in degrees per second
        assert sign * steps[-1] / H == pytest.approx(math.degrees(10.0 / 42.65), rel=0.05)
        assert got[:, 2] == pytest.approx(reference(lambda t, n=moment: (0.0, 0.0, n), (0.0, 0.0, 30.0), (0.0, 0.0), 10.0)[:, 2], abs=1e-6)


def test_body_forces_act_along_the_ned_axes_of_the_heading(otter: Path) -> None:
    """Heading 90 deg points east: surge thrust moves the hull east only. Heading 0 points north,
    and a sway force (to starboard) moves it east."""
    east_bound = simulate(otter, lambda t: (50.0, 0.0, 0.0), (10.0, 20.0, 90.0), (0.0, 0.0), duration=10.0)
    assert east_bound[-1, 1] - 20.0 > 5.0
    assert np.abs(east_bound[:, 0] - 10.0).max() < 1e-9 and np.all(east_bound[:, 2] == 90.0)
    north_bound = simulate(otter, lambda t: (50.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0), duration=10.0)
    assert north_bound[-1, 0] == pytest.approx(east_bound[-1, 1] - 20.0, rel=1e-12)
    assert np.all(north_bound[:, 1] == 0.0)
    # steady surge speed X / D11
    assert (north_bound[-1, 0] - north_bound[-2, 0]) / H == pytest.approx(50.0 / 77.55, rel=1e-3)
    starboard = simulate(otter, lambda t: (0.0, 20.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0), duration=10.0)
    assert starboard[-1, 1] > 0.5


def test_a_current_carries_the_hull_at_its_speed_when_no_force_acts(otter: Path) -> None:
    """At rest relative to the water and tau = 0, the hull drifts with the current: eta_dot = nu_c."""
    got = simulate(otter, lambda t: (0.0, 0.0, 0.0), (5.0, -3.0, 123.0), (0.4, -0.3))
    t = np.arange(got.shape[0]) * H
    assert got[:, 0] == pytest.approx(5.0 + 0.4 * t, abs=1e-9)
    assert got[:, 1] == pytest.approx(-3.0 - 0.3 * t, abs=1e-9)
    assert got[:, 2] == pytest.approx(123.0, abs=1e-12)  # degrees -> radians -> degrees


def test_variable_communication_steps_take_whole_sub_steps(otter: Path) -> None:
    """doStep(h) takes ceil(h / max_step) equal RK4 steps: 0.1 s with max_step 0.1 is one RK4 step,
    which this test computes itself."""
    tau = np.array([40.0, 5.0, 3.0])
    with open_plant(otter, inputs=INPUTS, outputs=OUTPUTS, interface="cs",
                    parameters={"max_step": 0.1, "heading0_deg": 45.0}) as plant:
        got = plant.step(0.0, 0.1, tau).copy()

    def f(y: np.ndarray) -> np.ndarray:
        return np.concatenate([rotation(y[2]) @ y[3:], np.linalg.solve(M, tau - coriolis(y[3:]) @ y[3:] - D @ y[3:])])

    y = np.array([0.0, 0.0, math.radians(45.0), 0.0, 0.0, 0.0])
    k1 = f(y)
    k2 = f(y + 0.05 * k1)
    k3 = f(y + 0.05 * k2)
    k4 = f(y + 0.1 * k3)
    y1 = y + 0.1 / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert got == pytest.approx([y1[0], y1[1], math.degrees(y1[2])], rel=1e-12, abs=1e-15)


def test_instances_in_one_process_keep_their_own_state(otter: Path) -> None:
    """A fleet loads one instance per hull into one process: stepped interleaved, each gives what
    it gives alone."""
    cases = [((0.0, 0.0, 0.0), (0.0, 0.0), lambda t: (40.0, 0.0, 4.0)),
             ((9.0, 1.0, 200.0), (0.5, 0.1), lambda t: (20.0, -5.0, -3.0))]
    alone = [simulate(otter, inputs, pose, current, duration=5.0) for pose, current, inputs in cases]
    plants = [open_plant(otter, inputs=INPUTS, outputs=OUTPUTS, interface="cs", instance_name=f"otter{i}",
                         parameters={"north0": pose[0], "east0": pose[1], "heading0_deg": pose[2],
                                     "current_north": current[0], "current_east": current[1]})
              for i, (pose, current, _) in enumerate(cases)]
    try:
        rows: list[list[np.ndarray]] = [[plant.outputs().copy()] for plant in plants]
        for k in range(50):
            for plant, (_, _, inputs), out in zip(plants, cases, rows):
                out.append(plant.step(k * H, H, inputs(k * H)).copy())
    finally:
        for plant in plants:
            plant.close()
    for together, by_itself in zip(rows, alone):
        assert np.array(together).tobytes() == by_itself.tobytes()


def test_invalid_parameter_fails_initialisation(otter: Path) -> None:
    with pytest.raises(FmuError, match=r"fmi2ExitInitializationMode returned (Error|Fatal)"):
        open_plant(otter, inputs=INPUTS, outputs=OUTPUTS, interface="cs", parameters={"max_step": 0.0})


# ---- the FMU file ---------------------------------------------------------------------------


def test_description_names_its_own_variables_with_units_and_passes_fmpy_validation(otter: Path) -> None:
    assert validate_fmu(str(otter)) == []
    description = read_model_description(str(otter))
    assert description.fmiVersion == "2.0" and description.coSimulation is not None
    assert description.modelExchange is None
    variables = {v.name: (v.causality, v.variability, v.unit) for v in description.modelVariables}
    assert variables == {
        "X_cmd": ("input", "continuous", "N"), "Y_cmd": ("input", "continuous", "N"),
        "N_cmd": ("input", "continuous", "N.m"),
        "north": ("output", "continuous", "m"), "east": ("output", "continuous", "m"),
        "heading_deg": ("output", "continuous", "deg"),
        "M11": ("parameter", "fixed", "kg"), "M22": ("parameter", "fixed", "kg"),
        "M23": ("parameter", "fixed", "kg.m"), "M33": ("parameter", "fixed", "kg.m2"),
        "D11": ("parameter", "fixed", "kg/s"), "D22": ("parameter", "fixed", "kg/s"),
        "D33": ("parameter", "fixed", "kg.m2/s"),
        "current_north": ("parameter", "fixed", "m/s"), "current_east": ("parameter", "fixed", "m/s"),
        "north0": ("parameter", "fixed", "m"), "east0": ("parameter", "fixed", "m"),
        "heading0_deg": ("parameter", "fixed", "deg"), "max_step": ("parameter", "fixed", "s"),
    }
    starts = {v.name: float(v.start) for v in description.modelVariables if v.causality == "parameter"}
    assert [starts[n] for n in ("M11", "M22", "M23", "M33", "D11", "D22", "D33")] == [
        85.5, 162.5, 12.25, 42.65, 77.55, 162.5, 42.65]
    assert starts["max_step"] == 0.01


# ---- the builder ----------------------------------------------------------------------------


def test_builder_caches_by_source_digest_and_force_rebuilds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COSIM_BUILD_DIR", str(tmp_path))
    first = ensure_python_fmu("otter")
    assert first == tmp_path / "fmus" / "otter-fmi2.fmu"
    assert digest_of(first) == source_digest("otter")
    with zipfile.ZipFile(first) as archive:
        assert archive.read(DIGEST_MEMBER).decode().strip() == source_digest("otter")
    stamp = first.stat().st_mtime_ns
    assert ensure_python_fmu("otter").stat().st_mtime_ns == stamp
    rebuilt = build_python_fmu("otter", force=True)
    assert rebuilt == first and rebuilt.stat().st_mtime_ns != stamp
    assert validate_fmu(str(rebuilt)) == []


def _private_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    sources = tmp_path / "fmus"
    shutil.copytree(python_models.FMU_SOURCES / "otter", sources / "otter")
    monkeypatch.setattr(python_models, "FMU_SOURCES", sources)
    return sources


def test_builder_rebuilds_when_the_source_changes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sources = _private_sources(tmp_path, monkeypatch)
    monkeypatch.setenv("COSIM_BUILD_DIR", str(tmp_path / "build"))
    before = digest_of(ensure_python_fmu("otter"))
    with open(sources / "otter" / "otter.py", "a") as script:
        script.write("# an edit\n")
    after = ensure_python_fmu("otter")
    assert digest_of(after) == source_digest("otter") != before
    assert not (sources / "otter" / "__pycache__").exists()  # the build wrote no bytecode into fmus/


def test_builder_errors_are_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(FmuError, match=r"^unknown Python FMU model 'tanker': expected one of otter$"):
        ensure_python_fmu("tanker")
    sources = _private_sources(tmp_path, monkeypatch)
    (sources / "otter" / "otter.py").write_text("import no_such_module_for_otter\n")
    with pytest.raises(FmuError) as caught:
        build_python_fmu("otter", out_dir=tmp_path / "out")
    assert str(caught.value) == (
        "building Python FMU otter with pythonfmu failed: "
        "ModuleNotFoundError: No module named 'no_such_module_for_otter'"
    )
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["otter-fmi2.fmu.lock"]

    def not_installed(name: str) -> str:
        raise python_models.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(python_models.metadata, "version", not_installed)
    with pytest.raises(FmuError, match=r"^pythonfmu is not installed, and the Python FMU models \(otter\) are built with it: pip install pythonfmu$"):
        ensure_python_fmu("otter")


def test_concurrent_builds_build_once_and_safely(tmp_path: Path) -> None:
    script = textwrap.dedent("""
        from cosim.fmu.python_models import ensure_python_fmu
        print(ensure_python_fmu("otter"))
    """)
    env = dict(os.environ, COSIM_BUILD_DIR=str(tmp_path))
    workers = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
               for _ in range(3)]
    outputs = [worker.communicate(timeout=120)[0].strip() for worker in workers]
    assert [w.returncode for w in workers] == [0, 0, 0]
    assert outputs == [str(tmp_path / "fmus" / "otter-fmi2.fmu")] * 3
    assert digest_of(Path(outputs[0])) == source_digest("otter")
    assert validate_fmu(outputs[0]) == []
    assert sorted(p.name for p in (tmp_path / "fmus").iterdir()) == ["otter-fmi2.fmu", "otter-fmi2.fmu.lock"]
