"""Every way an FMU or a request can be wrong gives one clear line naming the file and the problem.

Bad FMUs are made by rewriting a copy of a good one's archive.
"""

from __future__ import annotations

import logging
import re
import tempfile
import zipfile
from pathlib import Path

import pytest

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.errors import ConfigError, FmuError
from cosim.plant.plant import open_plant
from cosim.plant.ports import PortBinding, PortMap
from cosim.plant.solver import SolverSettings

from fmu_archives import rewritten, xml_edit


def opened(path: Path, **kwargs):
    kwargs.setdefault("inputs", VESSEL_INPUTS)
    kwargs.setdefault("outputs", VESSEL_OUTPUTS)
    return open_plant(path, **kwargs)


def fails(path: Path, **kwargs) -> str:
    with pytest.raises(FmuError) as caught:
        opened(path, **kwargs)
    message = str(caught.value)
    assert "\n" not in message
    return message


def real(fmi_version: int) -> str:
    return "Real" if fmi_version == 2 else "Float64"


def binaries(fmi_version: int) -> str:
    return "linux64" if fmi_version == 2 else "x86_64-linux"


# -- the archive --------------------------------------------------------------------------


def test_a_missing_file(tmp_path):
    path = tmp_path / "absent.fmu"
    assert fails(path) == f"{path}: no such file"


def test_not_a_zip(tmp_path):
    path = tmp_path / "vessel.fmu"
    path.write_bytes(b"this is not an FMU")
    assert fails(path) == f"{path}: not an FMU (not a zip archive)"


def test_no_model_description(vessel_fmu, tmp_path):
    path = rewritten(vessel_fmu, tmp_path / "bare.fmu", lambda n, c: None if n == "modelDescription.xml" else c)
    assert fails(path) == f"{path}: not an FMU (no modelDescription.xml in the archive)"


def test_invalid_xml(vessel_fmu, tmp_path):
    path = rewritten(vessel_fmu, tmp_path / "broken.fmu", xml_edit(lambda xml: xml[: len(xml) // 2]))
    assert re.fullmatch(re.escape(f"{path}: modelDescription.xml is not valid XML: ") + r".+, line \d+, column \d+.*",
                        fails(path))


def test_xml_against_the_schema(vessel_fmu, tmp_path):
    path = rewritten(vessel_fmu, tmp_path / "odd.fmu", xml_edit(lambda xml: xml.replace("<ModelVariables>", "<ModelVariables><Bogus/>", 1)))
    assert fails(path).startswith(f"{path}: modelDescription.xml breaks the FMI schema: ")


def test_an_unsupported_fmi_version(vessel_fmu, tmp_path):
    path = rewritten(vessel_fmu, tmp_path / "new.fmu", xml_edit(lambda xml: re.sub(r'fmiVersion="[^"]+"', 'fmiVersion="4.0"', xml)))
    assert fails(path) == f"{path}: FMI version '4.0' is not supported (expected 1.0, 2.0 or 3.x)"


def test_no_binary_for_this_platform(vessel_fmu, fmi_version, tmp_path):
    here = binaries(fmi_version)
    other = "win64" if fmi_version == 2 else "x86_64-windows"
    path = tmp_path / "elsewhere.fmu"
    with zipfile.ZipFile(vessel_fmu) as old, zipfile.ZipFile(path, "w") as new:
        for name in old.namelist():
            new.writestr(name.replace(f"binaries/{here}/", f"binaries/{other}/").replace(".so", ".dll"), old.read(name))
    assert fails(path) == (f"{path}: no binary for this platform "
                           f"(expected binaries/{here}/vessel3dof.so; the FMU has {other})")
    none = rewritten(vessel_fmu, tmp_path / "none.fmu", lambda n, c: None if n.startswith("binaries/") else c)
    assert fails(none) == (f"{none}: no binary for this platform "
                           f"(expected binaries/{here}/vessel3dof.so; the FMU has no binaries)")


# -- what the request needs -----------------------------------------------------------------


def test_the_fmi_version_asked_for(vessel_fmu, fmi_version):
    other = 5 - fmi_version
    assert fails(vessel_fmu, fmi_version=other) == (
        f"{vessel_fmu}: is an FMI {fmi_version}.0 FMU but FMI {other} was requested")
    with opened(vessel_fmu, fmi_version=fmi_version) as plant:
        assert plant.fmi_version == fmi_version


def test_an_interface_the_fmu_lacks(vessel_fmu, ball_fmu, tmp_path):
    assert fails(ball_fmu, inputs=(), outputs=("h",), interface="cs") == (
        f"{ball_fmu}: has no CoSimulation interface (it has ModelExchange)")
    path = rewritten(vessel_fmu, tmp_path / "cs_only.fmu", xml_edit(lambda xml: re.sub(r"<ModelExchange [^>]*/>", "", xml)))
    assert fails(path, interface="me") == f"{path}: has no ModelExchange interface (it has CoSimulation)"
    with opened(path) as plant:  # "auto" takes what there is
        assert plant.interface == "cs"
    with opened(vessel_fmu) as plant:  # and prefers model exchange
        assert plant.interface == "me"


# -- mapped variables, parameters, start values ----------------------------------------------


def mapped(inputs: dict[str, str] | None = None, outputs: dict[str, str] | None = None) -> PortMap:
    base = PortMap.identity(VESSEL_INPUTS, VESSEL_OUTPUTS)
    return PortMap(
        inputs={**base.inputs, **{k: PortBinding(v) for k, v in (inputs or {}).items()}},
        outputs={**base.outputs, **{k: PortBinding(v) for k, v in (outputs or {}).items()}},
    )


def test_a_mapped_variable_missing(vessel_fmu):
    assert fails(vessel_fmu, port_map=mapped(inputs={"tau_v": "tau_w"})) == (
        f"{vessel_fmu}: no variable named 'tau_w' (did you mean 'tau_v'?), mapped from canonical input 'tau_v'")
    assert fails(vessel_fmu, port_map=mapped(outputs={"psi": "heading"})) == (
        f"{vessel_fmu}: no variable named 'heading', mapped from canonical output 'psi'")


def test_a_mapped_variable_of_the_wrong_causality(vessel_fmu):
    assert fails(vessel_fmu, port_map=mapped(inputs={"tau_u": "x"})) == (
        f"{vessel_fmu}: variable 'x' (mapped from canonical input 'tau_u') has causality 'output'; expected 'input'")
    assert fails(vessel_fmu, port_map=mapped(inputs={"tau_r": "m_u"})) == (
        f"{vessel_fmu}: variable 'm_u' (mapped from canonical input 'tau_r') has causality 'parameter'; "
        "expected 'input'")
    assert fails(vessel_fmu, port_map=mapped(outputs={"x": "tau_u"})) == (
        f"{vessel_fmu}: variable 'tau_u' (mapped from canonical output 'x') has causality 'input'; "
        "expected 'output' or 'local'")


def test_a_mapped_variable_of_the_wrong_type(ball_fmu, fmi_version):
    integer = "Integer" if fmi_version == 2 else "Int32"
    assert fails(ball_fmu, inputs=(), outputs=("h", "count"),
                 port_map=PortMap(outputs={"h": PortBinding("h"), "count": PortBinding("bounces")})) == (
        f"{ball_fmu}: variable 'bounces' (mapped from canonical output 'count') is of type {integer}; "
        f"expected {real(fmi_version)}")


def test_a_port_map_without_a_binding(vessel_fmu):
    port_map = PortMap(inputs={"tau_u": PortBinding("tau_u")}, outputs=PortMap.identity((), VESSEL_OUTPUTS).outputs)
    with pytest.raises(ConfigError) as caught:
        opened(vessel_fmu, port_map=port_map)
    assert str(caught.value) == f"{vessel_fmu}: the port map has no binding for canonical input 'tau_v'"


def test_parameters_and_start_values_by_wrong_names(vessel_fmu):
    assert fails(vessel_fmu, parameters={"m_uu": 1.0}) == (
        f"{vessel_fmu}: no variable named 'm_uu' (did you mean 'm_u'?), given as a parameter")
    assert fails(vessel_fmu, parameters={"x": 1.0}) == (
        f"{vessel_fmu}: variable 'x' is not a settable parameter (causality 'output', variability 'continuous')")
    assert fails(vessel_fmu, start_values={"m_u": 1.0}) == (
        f"{vessel_fmu}: variable 'm_u' is a parameter: set it under parameters")
    assert fails(vessel_fmu, start_values={"u": 1.0}) == (
        f"{vessel_fmu}: variable 'u' takes no start value (causality 'output', initial 'calculated')")
    assert fails(vessel_fmu, start_values={"der(x)": 1.0}) == (
        f"{vessel_fmu}: variable 'der(x)' takes no start value (causality 'local', initial 'calculated')")


# -- failures while stepping -----------------------------------------------------------------


@pytest.mark.parametrize("interface,method", [("me", "rk4"), ("me", "cvode"), ("cs", "rk4")])
def test_an_fmu_error_while_stepping_carries_its_message_and_time(vessel_fmu, fmi_version, interface, method, caplog):
    function = {
        ("me", 2): "fmi2GetDerivatives", ("me", 3): "fmi3GetContinuousStateDerivatives",
        ("cs", 2): "fmi2DoStep", ("cs", 3): "fmi3DoStep",
    }[interface, fmi_version]
    pattern = re.compile(
        re.escape(f"{vessel_fmu}: {function} returned Error at t=") + r"(?P<t>[-+.e0-9]+): "
        r"u_r = (?P<u>[.e0-9]+) m/s exceeds the validity limit max_speed = 50 m/s at t = (?P<fmu_t>[.e0-9]+) s"
    )
    with caplog.at_level(logging.DEBUG, logger="cosim.plant.fmu"), \
            opened(vessel_fmu, interface=interface, solver=SolverSettings(method=method)) as plant:
        plant.step(0.0, 0.1, (100.0, 0.0, 0.0))
        with pytest.raises(FmuError) as caught:
            for k in range(1, 50):
                plant.step(k * 0.1, 0.1, (1e7, 0.0, 0.0))
        message = str(caught.value)
        match = pattern.fullmatch(message)
        assert match, message
        assert float(match["u"]) > 50.0
        t, fmu_t = float(match["t"]), float(match["fmu_t"])
        if interface == "me":
            assert fmu_t == pytest.approx(t, abs=1e-9)
        else:  # the call's time is the communication point; the FMU names its inner step's time
            assert t <= fmu_t <= t + 0.1
        assert 0.1 <= t < 0.2
        assert any("exceeds the validity limit" in r.getMessage() for r in caplog.records)
        with pytest.raises(FmuError) as again:
            plant.step(plant.time, 0.1, (0.0, 0.0, 0.0))
        assert str(again.value) == (f"{vessel_fmu}: the plant cannot go on after its FMU failed: "
                                    + message.removeprefix(f"{vessel_fmu}: "))


def test_programming_errors_are_value_errors(vessel_fmu):
    with opened(vessel_fmu) as plant:
        with pytest.raises(ValueError, match=r"expected 3 inputs \('tau_u', 'tau_v', 'tau_r'\), got 2"):
            plant.step(0.0, 0.1, (1.0, 2.0))
        with pytest.raises(ValueError, match=r"step size must be positive, got h=0\.0"):
            plant.step(0.0, 0.0, (1.0, 2.0, 3.0))
        with pytest.raises(ValueError, match=r"step starts at t=0\.5 but the plant is at t=0\.0"):
            plant.step(0.5, 0.1, (1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="the plant is closed"):
        plant.step(0.0, 0.1, (1.0, 2.0, 3.0))


def test_closing_removes_the_unpacked_files(vessel_fmu, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with opened(vessel_fmu):
        assert len(list(tmp_path.glob("cosim-fmu-*"))) == 1
    assert list(tmp_path.glob("cosim-fmu-*")) == []


def test_messages_reach_the_instance_that_logged_them(vessel_fmu, caplog):
    """FMI 2 messages all pass one process-wide logger proxy: each must still be routed to its
    own instance, and a failure of one plant must leave another of the same FMU working."""
    with caplog.at_level(logging.DEBUG, logger="cosim.plant.fmu"), \
            opened(vessel_fmu, instance_name="good") as good, opened(vessel_fmu, instance_name="bad") as bad:
        with pytest.raises(FmuError, match="exceeds the validity limit"):
            for k in range(50):
                bad.step(k * 0.1, 0.1, (1e7, 0.0, 0.0))
        for k in range(50):
            good.step(k * 0.1, 0.1, (100.0, 0.0, 0.0))
    errors = [r.getMessage() for r in caplog.records if "exceeds the validity limit" in r.getMessage()]
    assert errors and all(m.startswith(f"{vessel_fmu.name}:bad [Error]") for m in errors)
