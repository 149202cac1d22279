"""The project's own FMUs: they build, pass fmpy's validation, and compute eq. 5 of the paper.

The physics is checked against an independent numpy transcription of eq. 5 (matrices M, C, Phi
as written in docs/cpf-law.md), the CoSimulation integrator against a numpy RK4 with the same steps.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

from cosim.errors import FmuError
from cosim.fmu import build as fmu_build
from cosim.fmu.build import BUILTIN_MODELS, build_fmu, ensure_fmu

PAPER = {  # section 7 of the paper, and the current of the example
    "m_u": 421.8, "m_v": 1008.1, "I_r": 690.5,
    "X_u": -0.5, "X_uu": -23.1, "Y_uv": -926.0, "Y_ur": 227.6, "N_r": -0.26, "N_rr": -1764.2,
    "u_c": 1.0, "v_c": -1.0,
}
STATE_NAMES = ("x", "y", "psi", "u_r", "v_r", "r")
SOME_STATE = np.array([3.0, -2.0, 0.7, 1.3, -0.4, 0.15])
SOME_TAU = np.array([120.0, -35.0, 18.0])


def eq5(state: np.ndarray, tau: np.ndarray, p: dict[str, float] = PAPER) -> np.ndarray:
    """eta_dot = J(psi) nu_r + nu_c ; M nu_r_dot = tau - C(nu_r) nu_r + Phi(nu_r) phi."""
    psi, u_r, v_r, r = state[2:]
    nu_r = np.array([u_r, v_r, r])
    J = np.array([[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
    M = np.diag([p["m_u"], p["m_v"], p["I_r"]])
    C = np.array([[0.0, -p["m_v"] * r, 0.0], [p["m_u"] * r, 0.0, 0.0], [0.0, 0.0, 0.0]])
    Phi = np.array([
        [u_r, abs(u_r) * u_r, 0, 0, 0, 0],
        [0, 0, u_r * v_r, u_r * r, 0, 0],
        [0, 0, 0, 0, r, abs(r) * r],
    ])
    phi = np.array([p["X_u"], p["X_uu"], p["Y_uv"], p["Y_ur"], p["N_r"], p["N_rr"]])
    eta_dot = J @ nu_r + np.array([p["u_c"], p["v_c"], 0.0])
    nu_r_dot = np.linalg.solve(M, tau - C @ nu_r + Phi @ phi)
    return np.concatenate([eta_dot, nu_r_dot])


def rk4(state: np.ndarray, tau: np.ndarray, step: float, max_step: float) -> np.ndarray:
    """What doStep promises: ceil(step/max_step) equal classical RK4 sub-steps."""
    n = max(1, math.ceil(step / max_step * (1 - 1e-12)))
    h = step / n
    x = state.copy()
    for _ in range(n):
        k1 = eq5(x, tau)
        k2 = eq5(x + (h / 2) * k1, tau)
        k3 = eq5(x + (h / 2) * k2, tau)
        k4 = eq5(x + h * k3, tau)
        x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


# ---------------------------------------------------------------------------------------------
# Loading the FMUs with fmpy


@pytest.fixture(scope="module")
def fmus() -> dict[tuple[str, int], Path]:
    return {(model, version): ensure_fmu(model, version) for model in BUILTIN_MODELS for version in (2, 3)}


class Loaded:
    """One instantiated FMU with the messages its logger received; `vr` maps names to references."""

    def __init__(self, path: Path, version: int, kind: str, guid: str | None = None):
        self.messages: list[tuple[int, str, str]] = []
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.unzipdir = extract(str(path))
        token = guid or (self.md.guid if version == 2 else self.md.instantiationToken)
        classes = {(2, "ME"): FMU2Model, (2, "CS"): FMU2Slave, (3, "ME"): FMU3Model, (3, "CS"): FMU3Slave}
        self.fmu = classes[version, kind](
            guid=token, unzipDirectory=self.unzipdir, modelIdentifier=self.md.modelExchange.modelIdentifier,
            instanceName="under_test",
        )
        self.version = version

    def instantiate(self, logging_on: bool = True) -> None:
        if self.version == 2:
            self._callbacks = self._fmi2_callbacks()
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        else:
            self.fmu.instantiate(loggingOn=logging_on, logMessage=self._fmi3_logger)

    def _fmi2_callbacks(self) -> fmi2CallbackFunctions:
        def logger(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))  # formats the printf-style message as real importers do
        return callbacks

    def _fmi3_logger(self, env, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def get(self, *names: str) -> list[float]:
        vrs = [self.vr[n] for n in names]
        return self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs)

    def set(self, **values: float) -> None:
        vrs, vals = [self.vr[n] for n in values], list(values.values())
        self.fmu.setReal(vrs, vals) if self.version == 2 else self.fmu.setFloat64(vrs, vals)

    def get_int(self, name: str) -> int:
        return (self.fmu.getInteger if self.version == 2 else self.fmu.getInt32)([self.vr[name]])[0]

    def initialize(self, **start: float) -> None:
        self.set(**start)
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def derivatives(self, n: int) -> np.ndarray:
        dx = (ctypes.c_double * n)()
        (self.fmu.getDerivatives if self.version == 2 else self.fmu.getContinuousStateDerivatives)(dx, n)
        return np.array(dx)

    def states(self, n: int) -> np.ndarray:
        x = (ctypes.c_double * n)()
        self.fmu.getContinuousStates(x, n)
        return np.array(x)

    def set_states(self, values: np.ndarray) -> None:
        self.fmu.setContinuousStates((ctypes.c_double * len(values))(*values), len(values))

    def event_update(self) -> tuple:
        return self.fmu.newDiscreteStates() if self.version == 2 else self.fmu.updateDiscreteStates()

    def do_step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def errors(self) -> list[str]:
        return [text for status, _, text in self.messages if status >= 3]

    def close(self) -> None:
        self.fmu.freeInstance()  # also right after a failed instantiate: fmi*FreeInstance(NULL) is a no-op
        shutil.rmtree(self.unzipdir, ignore_errors=True)


@pytest.fixture
def load(fmus) -> Iterator:
    opened: list[Loaded] = []

    def open_fmu(model: str, version: int, kind: str, guid: str | None = None, logging_on: bool = True) -> Loaded:
        loaded = Loaded(fmus[model, version], version, kind, guid=guid)
        opened.append(loaded)
        loaded.instantiate(logging_on)
        return loaded

    open_fmu.opened = opened  # type: ignore[attr-defined]
    yield open_fmu
    for loaded in opened:
        loaded.close()


# ---------------------------------------------------------------------------------------------
# Building and validating


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", BUILTIN_MODELS)
def test_fmu_passes_fmpy_validation(fmus, model, version):
    assert validate_fmu(str(fmus[model, version])) == []


def test_vessel_offers_both_interfaces_and_bouncing_ball_model_exchange(fmus):
    for version in (2, 3):
        vessel = read_model_description(str(fmus["vessel3dof", version]))
        ball = read_model_description(str(fmus["bouncing_ball", version]))
        assert vessel.modelExchange and vessel.coSimulation
        assert ball.modelExchange and not ball.coSimulation
        assert vessel.numberOfContinuousStates == 6 and vessel.numberOfEventIndicators == 0
        assert ball.numberOfContinuousStates == 2 and ball.numberOfEventIndicators == 1


@pytest.mark.parametrize("version", [2, 3])
def test_every_fmi_function_is_exported(fmus, version):
    header = (fmu_build._fmi_headers() / f"fmi{version}Functions.h").read_text()
    declared = re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+);", header)
    assert len(declared) == (44 if version == 2 else 75)
    for model in BUILTIN_MODELS:
        unzipdir = extract(str(fmus[model, version]))
        try:
            folder = fmu_build.platform_folder(version)
            library = ctypes.CDLL(str(Path(unzipdir, "binaries", folder, f"{model}.so")))
            missing = [name for name in declared if not hasattr(library, name)]
        finally:
            shutil.rmtree(unzipdir, ignore_errors=True)
        assert missing == [], f"{model} FMI {version} does not export {missing}"


def test_vessel_description_carries_the_paper_defaults_and_units(fmus):
    md = read_model_description(str(fmus["vessel3dof", 3]))
    variables = {v.name: v for v in md.modelVariables}
    for name, value in PAPER.items():
        assert variables[name].causality == "parameter" and float(variables[name].start) == value
    assert float(variables["max_speed"].start) == 50.0 and float(variables["cs_max_step"].start) == 0.01
    assert variables["X_uu"].description.startswith("X_|u|u") and variables["N_rr"].description.startswith("N_|r|r")
    assert [variables[n].unit for n in ("tau_u", "tau_r", "psi", "r")] == ["N", "N.m", "rad", "rad/s"]
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in STATE_NAMES]
    for name in STATE_NAMES:
        assert (variables[name].causality, variables[name].initial) == ("output", "exact")


def test_ensure_fmu_reuses_the_cache_and_force_rebuilds(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_BUILD_DIR", str(tmp_path))
    first = ensure_fmu("bouncing_ball", 2)
    assert first == tmp_path / "fmus" / "bouncing_ball-fmi2.fmu"
    stamp = first.stat().st_mtime_ns
    assert ensure_fmu("bouncing_ball", 2).stat().st_mtime_ns == stamp
    rebuilt = build_fmu("bouncing_ball", 2, force=True)
    assert rebuilt == first and rebuilt.stat().st_mtime_ns != stamp
    assert validate_fmu(str(rebuilt)) == []


def _private_sources(tmp_path: Path, monkeypatch) -> Path:
    """A copy of fmus/ the build uses instead of the repository's, so a test may edit it."""
    sources = tmp_path / "fmus"
    shutil.copytree(fmu_build.FMU_SOURCES, sources)
    monkeypatch.setattr(fmu_build, "FMU_SOURCES", sources)
    monkeypatch.setattr(fmu_build, "COMMON_SOURCES", sources / "common")
    monkeypatch.setattr(fmu_build, "UNITS_FILE", sources / "common" / "units.json")
    return sources


def test_ensure_fmu_rebuilds_when_a_source_changes(tmp_path, monkeypatch):
    sources = _private_sources(tmp_path, monkeypatch)
    monkeypatch.setenv("COSIM_BUILD_DIR", str(tmp_path / "build"))
    before = ensure_fmu("bouncing_ball", 3)
    token = fmu_build.token_of(before)
    with open(sources / "bouncing_ball" / "model.c", "a") as source:
        source.write("/* an edit */\n")
    after = ensure_fmu("bouncing_ball", 3)
    assert fmu_build.token_of(after) not in (None, token)
    assert fmu_build.token_of(after) == fmu_build.instantiation_token("bouncing_ball", 3)


def test_compile_error_raises_fmu_error_with_the_compiler_message(tmp_path, monkeypatch):
    sources = _private_sources(tmp_path, monkeypatch)
    with open(sources / "bouncing_ball" / "model.c", "a") as source:
        source.write("this is not C;\n")
    with pytest.raises(FmuError, match=r"compiling FMU bouncing_ball \(FMI 2\) failed: .*model\.c.*error"):
        build_fmu("bouncing_ball", 2, out_dir=tmp_path / "out")
    assert not (tmp_path / "out" / "bouncing_ball-fmi2.fmu").exists()


def test_missing_compiler_raises_fmu_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-cosim")
    with pytest.raises(FmuError, match=r"^no C compiler found \(tried no-such-compiler-cosim\): install gcc or set CC$"):
        build_fmu("bouncing_ball", 2, out_dir=tmp_path, force=True)


def test_unknown_model_and_version_are_one_line_errors():
    assert {"bouncing_ball", "vessel3dof"} <= set(BUILTIN_MODELS)  # every folder of fmus/ with a model.json
    expected = re.escape(", ".join(BUILTIN_MODELS))
    with pytest.raises(FmuError, match=rf"^unknown FMU model 'tanker': expected one of {expected}$"):
        build_fmu("tanker", 2)
    with pytest.raises(FmuError, match=r"^unsupported FMI version 4: expected 1, 2 or 3$"):
        build_fmu("vessel3dof", 4)


def test_concurrent_ensure_fmu_builds_once_and_safely(tmp_path):
    script = textwrap.dedent("""
        from cosim.fmu.build import ensure_fmu
        print(ensure_fmu("bouncing_ball", 2))
    """)
    env = dict(os.environ, COSIM_BUILD_DIR=str(tmp_path))
    workers = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
               for _ in range(2)]
    outputs = [worker.communicate(timeout=60)[0].strip() for worker in workers]
    assert [w.returncode for w in workers] == [0, 0]
    assert outputs[0] == outputs[1] == str(tmp_path / "fmus" / "bouncing_ball-fmi2.fmu")
    assert validate_fmu(outputs[0]) == []
    assert sorted(p.name for p in (tmp_path / "fmus").iterdir()) == ["bouncing_ball-fmi2.fmu", "bouncing_ball-fmi2.fmu.lock"]


# ---------------------------------------------------------------------------------------------
# Vessel physics


@pytest.mark.parametrize("version", [2, 3])
def test_vessel_derivatives_equal_eq5(load, version):
    vessel = load("vessel3dof", version, "ME")
    vessel.initialize(**dict(zip(STATE_NAMES, SOME_STATE)), tau_u=SOME_TAU[0], tau_v=SOME_TAU[1], tau_r=SOME_TAU[2])
    expected = eq5(SOME_STATE, SOME_TAU)
    np.testing.assert_allclose(vessel.derivatives(6), expected, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(vessel.get(*(f"der({s})" for s in STATE_NAMES)), expected, rtol=1e-13, atol=1e-15)
    psi, u_r, v_r = SOME_STATE[2], SOME_STATE[3], SOME_STATE[4]
    J_T = np.array([[math.cos(psi), math.sin(psi)], [-math.sin(psi), math.cos(psi)]])
    np.testing.assert_allclose(vessel.get("u", "v"), np.array([u_r, v_r]) + J_T @ np.array([1.0, -1.0]), rtol=1e-14)

    # a second state set through the Model Exchange interface, as an integrator would
    other = SOME_STATE[::-1].copy()
    vessel.fmu.enterContinuousTimeMode()
    vessel.set_states(other)
    np.testing.assert_array_equal(vessel.states(6), other)
    np.testing.assert_allclose(vessel.derivatives(6), eq5(other, SOME_TAU), rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("version, max_step", [(2, None), (3, None), (2, 0.03), (3, 0.03)])
def test_cosimulation_step_matches_numpy_rk4(load, version, max_step):
    vessel = load("vessel3dof", version, "CS")
    start = dict(zip(STATE_NAMES, SOME_STATE)) | {"tau_u": SOME_TAU[0], "tau_v": SOME_TAU[1], "tau_r": SOME_TAU[2]}
    vessel.initialize(**start, **({"cs_max_step": max_step} if max_step else {}))
    vessel.do_step(0.0, 1.0)
    expected = rk4(SOME_STATE, SOME_TAU, 1.0, max_step or 0.01)
    np.testing.assert_allclose(vessel.get(*STATE_NAMES), expected, rtol=1e-12, atol=1e-12)
    assert vessel.get("der(u_r)")[0] == pytest.approx(eq5(expected, SOME_TAU)[3], rel=1e-12)


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_state_and_serialisation_restore_the_trajectory_bitwise(load, version):
    vessel = load("vessel3dof", version, "CS")
    vessel.initialize(**dict(zip(STATE_NAMES, SOME_STATE)), tau_u=300.0, tau_r=-40.0)
    vessel.do_step(0.0, 0.5)
    state = vessel.fmu.getFMUState()

    def continue_run() -> bytes:
        trajectory = []
        for k in range(3):
            vessel.do_step(0.5 + 0.25 * k, 0.25)
            trajectory.append(vessel.get(*STATE_NAMES, "u", "v"))
        return np.array(trajectory).tobytes()

    reference = continue_run()
    vessel.fmu.setFMUState(state)
    assert continue_run() == reference

    serialized = vessel.fmu.serializeFMUState(state)
    vessel.fmu.freeFMUState(state)
    restored = (vessel.fmu.deSerializeFMUstate if version == 2 else vessel.fmu.deserializeFMUState)(serialized)
    vessel.fmu.setFMUState(restored)
    assert continue_run() == reference

    # the bytes also carry the state into a fresh instance of the same FMU
    fresh = load("vessel3dof", version, "CS")
    fresh.initialize()
    restored_there = (fresh.fmu.deSerializeFMUstate if version == 2 else fresh.fmu.deserializeFMUState)(serialized)
    fresh.fmu.setFMUState(restored_there)
    vessel = fresh
    assert continue_run() == reference


@pytest.mark.parametrize("version", [2, 3])
def test_foreign_serialised_state_is_refused(load, version):
    vessel = load("vessel3dof", version, "CS")
    ball = load("bouncing_ball", version, "ME")
    serialized = vessel.fmu.serializeFMUState(vessel.fmu.getFMUState())
    with pytest.raises(FMICallException):
        (ball.fmu.deSerializeFMUstate if version == 2 else ball.fmu.deserializeFMUState)(serialized)
    assert any("are not a state serialised by this FMU" in e for e in ball.errors())


@pytest.mark.parametrize("version", [2, 3])
def test_wrong_guid_is_rejected_at_instantiate_with_a_logged_reason(fmus, load, version):
    wrong = "{00000000-0000-0000-0000-000000000000}"
    md = read_model_description(str(fmus["vessel3dof", version]))
    right = md.guid if version == 2 else md.instantiationToken
    with pytest.raises(Exception) as refused:  # fmpy raises a bare Exception here
        load("vessel3dof", version, "ME", guid=wrong)
    expected = "Failed to instantiate model" if version == 2 else "Failed to instantiate FMU"
    assert type(refused.value) is Exception and str(refused.value) == expected
    (rejected,) = load.opened
    name = "GUID" if version == 2 else "instantiationToken"
    assert rejected.errors() == [
        f'fmi{version}Instantiate: {name} "{wrong}" does not match this FMU\'s '
        f'{"GUID" if version == 2 else "token"} "{right}" (modelDescription.xml and binary differ)'
    ]


@pytest.mark.parametrize("version", [2, 3])
def test_speed_beyond_the_validity_limit_is_an_error_with_a_message(load, version):
    vessel = load("vessel3dof", version, "CS", logging_on=False)  # errors arrive even with logging off
    vessel.initialize(tau_u=1e6)
    with pytest.raises(FMICallException) as failure:
        vessel.do_step(0.0, 1.0)
    assert failure.value.status == 3
    (message,) = vessel.errors()
    assert re.fullmatch(
        r"u_r = [0-9.e+-]+ m/s exceeds the validity limit max_speed = 50 m/s at t = [0-9.e+-]+ s", message
    ), message
    assert float(message.split()[2]) > 50.0
    assert vessel.get("u_r", "x") == [0.0, 0.0]  # left where the failed step began

    model = load("vessel3dof", version, "ME")
    model.initialize()
    model.fmu.enterContinuousTimeMode()
    model.set_states(np.array([0.0, 0.0, 0.0, 1.0, -51.0, 0.0]))
    with pytest.raises(FMICallException):
        model.derivatives(6)
    assert model.errors() == ["v_r = -51 m/s exceeds the validity limit max_speed = 50 m/s at t = 0 s"]
    model.set_states(np.array([np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(FMICallException):
        model.derivatives(6)
    assert model.errors()[-1] == "state x = nan is not finite at t = 0 s"


@pytest.mark.parametrize("version", [2, 3])
def test_unsupported_calls_and_misuse_return_errors_with_messages(load, version):
    vessel = load("vessel3dof", version, "ME")
    with pytest.raises(FMICallException):
        vessel.set(**{"der(x)": 1.0})
    assert vessel.errors()[-1].endswith("variable der(x) (value reference 10) cannot be set in Instantiated")
    vessel.initialize()
    with pytest.raises(FMICallException):
        vessel.set(m_u=1.0)  # fixed parameter after initialization
    assert "variable m_u" in vessel.errors()[-1]
    with pytest.raises(FMICallException):
        vessel.fmu.getDirectionalDerivative([vessel.vr["der(x)"]], [vessel.vr["x"]], [1.0])
    assert "GetDirectionalDerivative is not supported by this FMU" in vessel.errors()[-1]


# ---------------------------------------------------------------------------------------------
# Bouncing ball: the raw ModelExchange calls an event-handling importer makes


@pytest.mark.parametrize("version", [2, 3])
def test_bouncing_ball_state_event(load, version):
    ball = load("bouncing_ball", version, "ME")
    ball.initialize(h=2.0)
    needs_update, terminate, _, changed, time_defined, next_time = ball.event_update()
    assert (needs_update, terminate, changed, time_defined, next_time) == (False, False, False, True, 1e10)
    ball.fmu.enterContinuousTimeMode()
    z = (ctypes.c_double * 1)()
    ball.fmu.getEventIndicators(z, 1)
    assert list(z) == [2.0]
    np.testing.assert_array_equal(ball.derivatives(2), [0.0, -9.81])

    # an integrator stepped just past the floor while falling: z changed sign
    ball.fmu.setTime(0.6)
    ball.set_states(np.array([-0.01, -3.0]))
    ball.fmu.getEventIndicators(z, 1)
    assert list(z) == [-0.01]
    ball.fmu.enterEventMode()
    needs_update, _, _, changed, _, _ = ball.event_update()
    assert (needs_update, changed) == (False, True)
    assert list(ball.states(2)) == [0.0, 0.7 * 3.0]
    assert ball.get_int("bounces") == 1
    assert not ball.event_update()[3]  # a second pass finds nothing left to do
    ball.fmu.enterContinuousTimeMode()
    np.testing.assert_allclose(ball.derivatives(2), [2.1, -9.81])
    assert any(cat == "logEvents" and text == "bounce 1 at t = 0.6 s, rebound speed 2.1 m/s" for _, cat, text in ball.messages)


@pytest.mark.parametrize("version", [2, 3])
def test_bouncing_ball_time_event_catches_it(load, version):
    ball = load("bouncing_ball", version, "ME", logging_on=False)
    ball.initialize(h=1.0, t_catch=0.25)
    *_, time_defined, next_time = ball.event_update()
    assert (time_defined, next_time) == (True, 0.25)
    ball.fmu.enterContinuousTimeMode()
    ball.fmu.setTime(0.25)
    ball.set_states(np.array([0.69, -2.45]))
    ball.fmu.enterEventMode()
    _, _, _, changed, time_defined, _ = ball.event_update()
    assert changed and not time_defined
    assert list(ball.states(2)) == [0.69, 0.0]
    ball.fmu.enterContinuousTimeMode()
    np.testing.assert_array_equal(ball.derivatives(2), [0.0, 0.0])
    assert ball.messages == []  # event messages are debug logging, off here


# ---------------------------------------------------------------------------------------------
# The `cosim fmu` verbs


def test_cli_build_prints_the_paths(fmus, capsys):
    from cosim.cli import main

    assert main(["fmu", "build", "--model", "vessel3dof", "--fmi", "2"]) == 0
    assert capsys.readouterr().out.splitlines() == [str(fmus["vessel3dof", 2])]


def test_cli_inspect_lists_interfaces_platforms_and_variables(fmus, capsys):
    from cosim.cli import main

    assert main(["fmu", "inspect", str(fmus["vessel3dof", 3])]) == 0
    out = capsys.readouterr().out
    assert "FMI version:   3.0" in out
    assert "interfaces:    ModelExchange, CoSimulation" in out
    assert f"platforms:     {fmu_build.platform_folder(3)}" in out
    assert re.search(r"^\s+tau_r\s+3\s+Float64\s+input\s+continuous\s+0\.0\s+N\.m$", out, re.MULTILINE)
    assert re.search(r"^\s+N_rr\s+\d+\s+Float64\s+parameter\s+fixed\s+-1764\.2\s+kg\.m2/rad2$", out, re.MULTILINE)


def test_cli_validate_reports_problems_with_a_non_zero_exit(fmus, tmp_path, capsys):
    import zipfile

    from cosim.cli import main

    good = fmus["bouncing_ball", 2]
    assert main(["fmu", "validate", str(good)]) == 0
    assert capsys.readouterr().out == f"{good}: no problems found\n"

    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(good) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'<Real start="9.81" unit="m/s2" />', b'<Real unit="m/s2" />')
            target.writestr(item, data)
    assert main(["fmu", "validate", str(broken)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{broken}: 1 problem(s)"
    assert re.fullmatch(r'  - Variable "g" \(line \d+\) has no start value\.', lines[1])


def test_cli_bad_files_are_one_line_errors(tmp_path, capsys):
    from cosim.cli import main

    missing, text = tmp_path / "missing.fmu", tmp_path / "text.fmu"
    text.write_text("not a zip")
    assert main(["fmu", "inspect", str(missing)]) == 2
    assert main(["fmu", "validate", str(text)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"cosim: error: {missing}: no such file",
        f"cosim: error: {text}: not an FMU (expected a zip archive containing modelDescription.xml)",
    ]
