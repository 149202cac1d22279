"""FMI 1.0: the project's vessel (and bouncing ball) built as FMI for Model Exchange 1.0 and FMI
for Co-Simulation 1.0 from the same C source, run through the same Plant as FMI 2 and 3.

Every version is checked against the numpy transcription of eq. 5 in test_plant_vessel.py
(RK4 over the same steps), the ball against its exact solution (test_plant_events.py); FMI 1
and FMI 2 runs of a whole scenario must give the same bits (the same C model underneath).
"""

from __future__ import annotations

import ctypes
import functools
import inspect
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMU1Model, FMU1Slave
from fmpy.validation import validate_fmu
from lxml import etree
from scipy.integrate import solve_ivp
from test_plant_events import V1, E, bounces_seen, exact_state, impact_times
from test_plant_vessel import Vessel, run_plant, run_reference, tau_at

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.assembly import fmu_file
from cosim.config.loading import load_scenario
from cosim.errors import FmuError
from cosim.fmu import build as fmu_build
from cosim.fmu.build import ensure_fmu
from cosim.log.reader import load_run
from cosim.plan import make_plan
from cosim.plant.plant import open_plant
from cosim.plant.solver import SolverSettings
from cosim.run import run_scenario

PAPER_SCENARIO = Path(__file__).resolve().parent.parent / "configs" / "paper.yaml"
H = 0.1
STEPS = 300  # 30 s: the vessel turns and speeds up (checked below)


def fmi1(model: str, interface: str) -> Path:
    return ensure_fmu(model, 1, interface=interface)


@functools.cache
def reference(inner: int) -> np.ndarray:
    """Eq. 5 by numpy RK4, `inner` equal steps per macro step, inputs held: tau_at(k h)."""
    return run_reference(Vessel(), np.zeros(6), H, STEPS, inner)


# -- the files -------------------------------------------------------------------------------


def test_one_fmu_per_fmi1_standard_with_its_own_name_and_guid():
    me, cs = fmi1("vessel3dof", "me"), fmi1("vessel3dof", "cs")
    assert (me.name, cs.name) == ("vessel3dof-fmi1me.fmu", "vessel3dof-fmi1cs.fmu")
    assert ensure_fmu("vessel3dof", 1) == me  # "auto" is model exchange
    roots = {}
    for path in (me, cs):
        with zipfile.ZipFile(path) as archive:
            assert sorted(archive.namelist()) == ["binaries/linux64/vessel3dof.so", "modelDescription.xml"]
            roots[path] = etree.fromstring(archive.read("modelDescription.xml"))
    for root in roots.values():
        assert (root.get("fmiVersion"), root.get("modelIdentifier")) == ("1.0", "vessel3dof")
        assert (root.get("numberOfContinuousStates"), root.get("numberOfEventIndicators")) == ("6", "0")
    assert roots[me].find("Implementation") is None
    assert roots[cs].find("Implementation/CoSimulation_StandAlone/Capabilities") is not None
    assert roots[me].get("guid") != roots[cs].get("guid")
    assert roots[me].get("guid") == fmu_build.instantiation_token("vessel3dof", 1, "me")
    # FMI 1.0 has no parameter causality: an internal variable of variability "parameter"
    m_u = roots[cs].find("ModelVariables/ScalarVariable[@name='m_u']")
    assert (m_u.get("causality"), m_u.get("variability"), m_u.find("Real").get("start")) == ("internal", "parameter", "421.8")
    # model exchange: the outputs name the inputs they depend on directly (none: all are states)
    x = roots[me].find("ModelVariables/ScalarVariable[@name='x']")
    assert x.find("DirectDependency") is not None and list(x.find("DirectDependency")) == []


@pytest.mark.parametrize("model,interface", [("vessel3dof", "me"), ("vessel3dof", "cs"), ("bouncing_ball", "me")])
def test_fmi1_fmus_pass_fmpy_validation(model, interface):
    path = fmi1(model, interface)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "1.0"
    assert (md.modelExchange is not None, md.coSimulation is not None) == (interface == "me", interface == "cs")
    assert {v.name: v.causality for v in md.modelVariables}["tau_u" if model == "vessel3dof" else "g"] == (
        "input" if model == "vessel3dof" else "parameter")


# The functions of each standard, as its header declares them (without the modelIdentifier_ prefix).
FMI1_ME_FUNCTIONS = {
    "fmiGetModelTypesPlatform", "fmiGetVersion", "fmiInstantiateModel", "fmiFreeModelInstance",
    "fmiSetDebugLogging", "fmiSetTime", "fmiSetContinuousStates", "fmiCompletedIntegratorStep",
    "fmiSetReal", "fmiSetInteger", "fmiSetBoolean", "fmiSetString", "fmiInitialize", "fmiGetDerivatives",
    "fmiGetEventIndicators", "fmiGetReal", "fmiGetInteger", "fmiGetBoolean", "fmiGetString", "fmiEventUpdate",
    "fmiGetContinuousStates", "fmiGetNominalContinuousStates", "fmiGetStateValueReferences", "fmiTerminate",
}
FMI1_CS_FUNCTIONS = {
    "fmiGetTypesPlatform", "fmiGetVersion", "fmiInstantiateSlave", "fmiInitializeSlave", "fmiTerminateSlave",
    "fmiResetSlave", "fmiFreeSlaveInstance", "fmiSetDebugLogging", "fmiSetRealInputDerivatives",
    "fmiGetRealOutputDerivatives", "fmiCancelStep", "fmiDoStep", "fmiGetStatus", "fmiGetRealStatus",
    "fmiGetIntegerStatus", "fmiGetBooleanStatus", "fmiGetStringStatus",
    "fmiSetReal", "fmiSetInteger", "fmiSetBoolean", "fmiSetString", "fmiGetReal", "fmiGetInteger",
    "fmiGetBoolean", "fmiGetString",
}


def exported(library: Path) -> set[str]:
    """The dynamic symbols a shared library defines (its ELF .dynsym, read by nm)."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm is not installed")
    out = subprocess.run([nm, "-D", "--defined-only", str(library)], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


@pytest.mark.parametrize("interface,functions,fmpy_class", [("me", FMI1_ME_FUNCTIONS, FMU1Model),
                                                             ("cs", FMI1_CS_FUNCTIONS, FMU1Slave)])
def test_each_fmi1_library_exports_its_standard_prefixed_by_the_model_identifier(interface, functions, fmpy_class):
    assert len(FMI1_ME_FUNCTIONS) == 24 and len(FMI1_CS_FUNCTIONS) == 25
    unzipdir = extract(str(fmi1("vessel3dof", interface)))
    try:
        library = Path(unzipdir, "binaries", "linux64", "vessel3dof.so")
        assert exported(library) == {f"vessel3dof_{name}" for name in functions}
        # and everything fmpy resolves when it loads the library is among them
        wanted = {"fmi" + name[4:] for name, _ in inspect.getmembers(fmpy_class) if name.startswith("fmi1")}
        assert wanted <= functions
        handle = ctypes.CDLL(str(library))
        handle.vessel3dof_fmiGetVersion.restype = ctypes.c_char_p
        assert handle.vessel3dof_fmiGetVersion() == b"1.0"
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)


def test_fmi1_requests_that_cannot_be_built_are_one_line_errors():
    with pytest.raises(FmuError) as caught:
        ensure_fmu("bouncing_ball", 1, interface="cs")
    assert str(caught.value) == "FMU model 'bouncing_ball' has no CoSimulation interface, so no FMI 1.0 Co-Simulation FMU"
    with pytest.raises(FmuError) as caught:
        ensure_fmu("vessel3dof", 1, interface="both")
    assert str(caught.value) == "unknown FMU interface 'both': expected 'me', 'cs' or 'auto'"


# -- the vessel through the plant, every FMI version, against eq. 5 ------------------------------


def vessel_fmu(version: int, interface: str) -> Path:
    return fmi1("vessel3dof", interface) if version == 1 else ensure_fmu("vessel3dof", version)


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("interface,substeps", [("me", 1), ("me", 3), ("cs", None)], ids=["me-rk4", "me-rk4x3", "cs"])
def test_every_fmi_version_matches_eq5_rk4(version, interface, substeps):
    kwargs = ({"solver": SolverSettings(method="rk4", substeps=substeps)} if interface == "me"
              else {"parameters": {"cs_max_step": 0.01}})  # doStep: ceil(0.1 / 0.01) = 10 RK4 steps
    with open_plant(vessel_fmu(version, interface), inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS,
                    interface=interface, **kwargs) as plant:
        assert (plant.fmi_version, plant.interface) == (version, interface)
        got = run_plant(plant, H, STEPS)
        assert plant.time == STEPS * H
    expected = reference(substeps if interface == "me" else 10)
    assert np.max(np.abs(expected[:, 3])) > 1.0 and np.ptp(expected[:, 2]) > 0.5  # it really moves
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_fmi1_model_exchange_by_cvode_matches_dop853():
    h, steps = 0.5, 40  # 20 s
    with open_plant(fmi1("vessel3dof", "me"), inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS,
                    solver=SolverSettings(method="cvode", rtol=1e-11)) as plant:
        got = run_plant(plant, h, steps)
    vessel, rows = Vessel(), [np.zeros(6)]
    for k in range(steps):
        tau = tau_at(k * h)
        sol = solve_ivp(lambda t, s, tau=tau: vessel.rhs(s, tau), (k * h, (k + 1) * h), rows[-1],
                        method="DOP853", rtol=1e-12, atol=1e-12)
        rows.append(sol.y[:, -1])
    np.testing.assert_allclose(got, np.array(rows), rtol=0, atol=1e-6)


@pytest.mark.parametrize("interface", ["me", "cs"])
def test_fmi1_parameters_and_start_values_by_name(interface):
    start = {"x": 5.0, "y": -3.0, "psi": 0.3, "u_r": 1.2, "v_r": -0.1, "r": 0.02}
    parameters = {"m_u": 500.0, "u_c": 0.5, "v_c": 0.25, "N_rr": -1500.0}
    if interface == "cs":
        parameters["cs_max_step"] = 0.1
    with open_plant(fmi1("vessel3dof", interface), inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS,
                    start_values=start, parameters=parameters) as plant:
        np.testing.assert_array_equal(plant.outputs(), list(start.values()))
        assert plant.get_variable("m_u") == 500.0
        got = run_plant(plant, H, 100)
    vessel = Vessel(m_u=500.0, u_c=0.5, v_c=0.25, N_rr=-1500.0)
    expected = run_reference(vessel, np.array(list(start.values())), H, 100, inner=1)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_an_fmi1_request_the_fmu_cannot_meet_is_one_line(tmp_path):
    me, cs = fmi1("vessel3dof", "me"), fmi1("vessel3dof", "cs")
    for path, asked, has in ((me, "cs", "ModelExchange"), (cs, "me", "CoSimulation")):
        with pytest.raises(FmuError) as caught:
            open_plant(path, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface=asked)
        wanted = {"me": "ModelExchange", "cs": "CoSimulation"}[asked]
        assert str(caught.value) == f"{path}: has no {wanted} interface (it has {has})"
    with pytest.raises(FmuError) as caught:
        open_plant(me, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, fmi_version=2)
    assert str(caught.value) == f"{me}: is an FMI 1.0 FMU but FMI 2 was requested"
    with pytest.raises(FmuError) as caught:
        open_plant(me, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, start_values={"der(x)": 1.0})
    assert str(caught.value) == (f"{me}: variable 'der(x)' takes no start value "
                                 "(causality 'local', no start value declared)")


# -- failures, and the FMU's own messages -----------------------------------------------------


@pytest.mark.parametrize("interface,method,function", [("me", "rk4", "fmiGetDerivatives"),
                                                        ("me", "cvode", "fmiGetDerivatives"),
                                                        ("cs", "rk4", "fmiDoStep")])
def test_an_fmi1_error_while_stepping_carries_the_fmus_message(interface, method, function):
    path = fmi1("vessel3dof", interface)
    pattern = re.compile(
        re.escape(f"{path}: {function} returned Error at t=") + r"[-+.e0-9]+: "
        r"u_r = [.e0-9]+ m/s exceeds the validity limit max_speed = 50 m/s at t = [.e0-9]+ s"
    )
    with open_plant(path, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface=interface,
                    solver=SolverSettings(method=method), instance_name="bad") as bad, \
            open_plant(path, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface=interface,
                       solver=SolverSettings(method=method), instance_name="good") as good:
        with pytest.raises(FmuError) as caught:
            for k in range(50):
                bad.step(k * 0.1, 0.1, (1e7, 0.0, 0.0))
        assert pattern.fullmatch(str(caught.value)), str(caught.value)
        for k in range(50):  # the other instance of the same FMU goes on, with nothing logged against it
            good.step(k * 0.1, 0.1, (100.0, 0.0, 0.0))
        assert good._access.log.last_message() is None
        assert "exceeds the validity limit" in bad._access.log.last_message()


@pytest.mark.parametrize("interface,function", [("me", "fmiInstantiateModel"), ("cs", "fmiInstantiateSlave")])
def test_a_guid_the_binary_refuses_is_named_with_the_fmus_reason(interface, function, tmp_path):
    """The FMU logs before instantiate has returned its pointer: the message must still reach
    the instance being made."""
    source = fmi1("vessel3dof", interface)
    token = fmu_build.instantiation_token("vessel3dof", 1, interface)
    other = "{00000000-0000-0000-0000-000000000000}"
    path = tmp_path / "other_guid.fmu"
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as new:
        for name in old.namelist():
            content = old.read(name)
            new.writestr(name, content.replace(token.encode(), other.encode()) if name.endswith(".xml") else content)
    with pytest.raises(FmuError) as caught:
        open_plant(path, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS)
    assert str(caught.value) == (
        f'{path}: {function} returned Error at t=0: {function}: GUID "{other}" does not match this '
        f'FMU\'s GUID "{token}" (modelDescription.xml and binary differ)')


# -- events: the bouncing ball as FMI for Model Exchange 1.0 ----------------------------------


@pytest.mark.parametrize("solver,tol", [(SolverSettings(method="rk4"), 2e-10),
                                        (SolverSettings(method="cvode", rtol=1e-12), 1e-7)], ids=["rk4", "cvode"])
def test_fmi1_state_events_at_the_exact_impacts(solver, tol):
    with open_plant(fmi1("bouncing_ball", "me"), inputs=(), outputs=("h", "v"), solver=solver) as plant:
        times, speeds, rows = bounces_seen(plant, 0.01, 2.0)
        assert plant.get_variable("bounces") == len(times) == 4
    np.testing.assert_allclose(times, impact_times(4), rtol=0, atol=tol)
    np.testing.assert_allclose(speeds, [E ** (k + 1) * V1 for k in range(4)], rtol=0, atol=tol)
    np.testing.assert_allclose(rows[:, 1:], [exact_state(t) for t in rows[:, 0]], rtol=0, atol=tol)


def test_fmi1_time_event_from_initialization_lands_mid_step():
    """fmiInitialize announces the catch (its eventInfo's nextEventTime); RK4 cuts the step there."""
    t_catch = 1.234
    with open_plant(fmi1("bouncing_ball", "me"), inputs=(), outputs=("h", "v"), parameters={"t_catch": t_catch}) as plant:
        _, _, rows = bounces_seen(plant, 0.1, 2.5)
        assert plant.get_variable("bounces") == 2
    after = rows[rows[:, 0] > t_catch]
    np.testing.assert_allclose(after[:, 1], exact_state(t_catch)[0], rtol=0, atol=2e-10)
    np.testing.assert_array_equal(after[:, 2], 0.0)


# -- a whole scenario ----------------------------------------------------------------------------


@pytest.mark.parametrize("interface", ["me", "cs"])
def test_a_scenario_on_fmi1_gives_the_bits_of_fmi2(interface, tmp_path):
    runs = {}
    for version in (1, 2):
        log = tmp_path / f"fmi{version}.mcap"
        scenario = load_scenario(PAPER_SCENARIO, ["time.duration=3", f"fleet_defaults.fmu.fmi_version={version}",
                                                  f"fleet_defaults.fmu.interface={interface}"])
        expected = f"vessel3dof-fmi1{interface}.fmu" if version == 1 else "vessel3dof-fmi2.fmu"
        assert {fmu_file(v.fmu).name for v in make_plan(scenario).vessels} == {expected}
        run_scenario(scenario, run_id=f"fmi{version}", log_path=log, figures=False)
        runs[version] = load_run(log)
    for vessel_id, fields in runs[2].vessels.items():
        assert fields["x"].size == 31
        for name, values in fields.items():
            assert np.array_equal(values, runs[1].vessels[vessel_id][name]), (vessel_id, name)
