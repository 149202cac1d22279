"""FMUs that are wrong in ways fmpy reports badly: each gives one line naming the file and the
actual problem (a wrong modelIdentifier, a damaged archive member, a variable without a
valueReference, an FMI 3 array where a scalar is needed), and a binary that fails to load
leaves the process able to load the next FMU.

Bad FMUs are copies of the project's own with their archive or XML rewritten.
"""

from __future__ import annotations

import os
import re
import struct
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_plant_vessel import Vessel, rk4

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.cli import main
from cosim.errors import FmuError
from cosim.fmu.build import ensure_fmu, platform_folder
from cosim.plant.plant import open_plant
from cosim.plant.ports import PortBinding, PortMap

from fmu_archives import rewritten, xml_edit

# (FMI version, interface): the three versions, FMI 1 once per standard
FLAVOURS = [(1, "me"), (1, "cs"), (2, "me"), (3, "me")]
FLAVOUR_IDS = ["fmi1me", "fmi1cs", "fmi2", "fmi3"]


def vessel(version: int, interface: str) -> Path:
    return ensure_fmu("vessel3dof", version, interface=interface)


def damaged(path: Path, member: str, damage: Callable[[bytes], bytes]) -> Path:
    """Overwrite the stored bytes of one member in place (headers, sizes and CRC-32 unchanged)."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(member)
    data = bytearray(path.read_bytes())
    name_length, extra_length = struct.unpack("<HH", data[info.header_offset + 26:info.header_offset + 30])
    start = info.header_offset + 30 + name_length + extra_length
    end = start + info.compress_size
    data[start:end] = damage(bytes(data[start:end]))
    path.write_bytes(bytes(data))
    return path


def fails(path: Path, **kwargs) -> str:
    kwargs.setdefault("inputs", VESSEL_INPUTS)
    kwargs.setdefault("outputs", VESSEL_OUTPUTS)
    with pytest.raises(FmuError) as caught:
        open_plant(path, **kwargs)
    message = str(caught.value)
    assert "\n" not in message
    return message


# -- a modelIdentifier that names no binary ---------------------------------------------------


@pytest.mark.parametrize("version,interface", FLAVOURS, ids=FLAVOUR_IDS)
def test_a_wrong_model_identifier_names_the_missing_binary_and_what_is_there(version, interface, tmp_path):
    path = rewritten(vessel(version, interface), tmp_path / "renamed.fmu",
                     xml_edit(lambda xml: xml.replace('modelIdentifier="vessel3dof"', 'modelIdentifier="vessel_3dof"')))
    folder = f"binaries/{platform_folder(version)}"
    assert fails(path, interface=interface) == (
        f"{path}: the binary {folder}/vessel_3dof.so named by modelIdentifier 'vessel_3dof' is missing "
        f"({folder} holds vessel3dof.so)")


# -- a damaged archive ---------------------------------------------------------------------


@pytest.mark.parametrize("version,interface", FLAVOURS, ids=FLAVOUR_IDS)
def test_a_binary_that_fails_its_crc_names_the_member(version, interface, tmp_path):
    binary = f"binaries/{platform_folder(version)}/vessel3dof.so"
    path = rewritten(vessel(version, interface), tmp_path / "crc.fmu", lambda n, c: c, stored=(binary,))
    damaged(path, binary, lambda data: data[:1000] + bytes([data[1000] ^ 0xFF]) + data[1001:])
    assert fails(path, interface=interface) == f"{path}: the archive is corrupt: {binary} fails its CRC-32 check"


def test_a_binary_that_does_not_decompress_names_the_member(tmp_path):
    """What fmpy reports as a bare "Error -3 while decompressing data"."""
    binary = f"binaries/{platform_folder(2)}/vessel3dof.so"
    path = rewritten(vessel(2, "me"), tmp_path / "deflate.fmu", lambda n, c: c)
    damaged(path, binary, lambda data: b"\xff" * len(data))  # block type 3: reserved, invalid
    assert fails(path) == (f"{path}: the archive is corrupt: {binary} cannot be decompressed "
                           "(Error -3 while decompressing data: invalid block type)")


def test_a_damaged_member_besides_the_binary_is_named_when_unpacking(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where the plant unpacks
    source = vessel(2, "me")
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(tmp_path / "res.fmu", "w", zipfile.ZIP_DEFLATED) as new:
        for name in old.namelist():
            new.writestr(name, old.read(name))
        new.writestr("resources/table.txt", b"0 1 2 3\n" * 100, zipfile.ZIP_STORED)
    path = damaged(tmp_path / "res.fmu", "resources/table.txt", lambda data: b"9" + data[1:])
    assert fails(path) == f"{path}: the archive is corrupt: resources/table.txt fails its CRC-32 check"
    assert list(tmp_path.glob("cosim-fmu-*")) == []  # nothing left unpacked


# -- a variable without a valueReference ------------------------------------------------------


@pytest.mark.parametrize("version,interface", FLAVOURS, ids=FLAVOUR_IDS)
def test_a_variable_without_value_reference_is_named_by_inspect_validate_and_the_plant(
        version, interface, tmp_path, capsys):
    def drop(xml: str) -> str:
        return re.sub(r'(name="N_rr") valueReference="\d+"', r"\1", xml)

    path = rewritten(vessel(version, interface), tmp_path / "no_vr.fmu", xml_edit(drop))
    with zipfile.ZipFile(path) as archive:
        lines = archive.read("modelDescription.xml").decode().splitlines()
    line = next(i for i, text in enumerate(lines, start=1) if 'name="N_rr"' in text)
    problem = f"{path}: variable 'N_rr' has no valueReference (modelDescription.xml line {line})"
    assert main(["fmu", "inspect", str(path)]) == 2
    assert main(["fmu", "validate", str(path)]) == 2
    assert capsys.readouterr().err.splitlines() == [f"cosim: error: {problem}"] * 2
    assert fails(path, interface=interface) == problem


# -- FMI 3 arrays ----------------------------------------------------------------------------

ARRAYS = (
    '<Float64 name="thrust" valueReference="1000" causality="input" variability="continuous" start="0 0 0">'
    '<Dimension start="3"/></Float64>'
    '<Float64 name="gains" valueReference="1001" causality="parameter" variability="fixed" start="1 2 3 4">'
    '<Dimension start="2"/><Dimension start="2"/></Float64>'
)


@pytest.fixture
def with_arrays(tmp_path) -> Path:
    """The FMI 3 vessel with two array variables it does not use (its binary knows nothing of them)."""
    return rewritten(vessel(3, "me"), tmp_path / "arrays.fmu",
                     xml_edit(lambda xml: xml.replace("</ModelVariables>", ARRAYS + "</ModelVariables>", 1)))


def test_array_variables_nobody_uses_do_not_stop_the_plant(with_arrays):
    with open_plant(with_arrays, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS) as plant, \
            open_plant(vessel(3, "me"), inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS) as plain:
        for k in range(20):
            got = plant.step(k * 0.1, 0.1, (300.0, 10.0, 5.0)).copy()
            np.testing.assert_array_equal(got, plain.step(k * 0.1, 0.1, (300.0, 10.0, 5.0)))


def test_an_array_used_as_a_port_parameter_or_start_value_is_not_supported(with_arrays):
    path = with_arrays
    port_map = PortMap(inputs={**PortMap.identity(VESSEL_INPUTS, ()).inputs, "tau_u": PortBinding("thrust")},
                       outputs=PortMap.identity((), VESSEL_OUTPUTS).outputs)
    assert fails(path, port_map=port_map) == (
        f"{path}: variable 'thrust' (mapped from canonical input 'tau_u') is an array of shape 3 "
        "(FMI 3 <Dimension>); array variables are not supported")
    assert fails(path, parameters={"gains": 1.0}) == (
        f"{path}: variable 'gains' (given as a parameter) is an array of shape 2x2 "
        "(FMI 3 <Dimension>); array variables are not supported")
    assert fails(path, start_values={"thrust": 0.0}) == (
        f"{path}: variable 'thrust' (given a start value) is an array of shape 3 "
        "(FMI 3 <Dimension>); array variables are not supported")
    with open_plant(path, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS) as plant:
        with pytest.raises(FmuError) as caught:
            plant.get_variable("gains")
        assert str(caught.value) == (f"{path}: variable 'gains' (read or set by name) is an array of shape 2x2 "
                                     "(FMI 3 <Dimension>); array variables are not supported")
        plant.step(0.0, 0.1, (0.0, 0.0, 0.0))  # a refused lookup is no FMU failure


# -- one binary that fails to load must not break the next ----------------------------------------


@pytest.mark.parametrize("version,interface", FLAVOURS, ids=FLAVOUR_IDS)
def test_a_binary_that_will_not_load_leaves_the_next_fmu_loadable(version, interface, tmp_path):
    """fmpy changes into binaries/<platform> to load a library and stays there when the load
    fails; that folder is then deleted, and every later load failed in a directory that no
    longer exists."""
    good = vessel(version, interface)
    binary = f"binaries/{platform_folder(version)}/vessel3dof.so"
    bad = rewritten(good, tmp_path / "garbage.fmu", lambda n, c: b"not a shared library\n" * 64 if n == binary else c)
    cwd = os.getcwd()
    with open_plant(good, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface=interface) as first:
        first.step(0.0, 0.1, (100.0, 0.0, 0.0))
    assert fails(bad, interface=interface) == (
        f"{bad}: cannot load its binary: Failed to load shared library {binary}. {binary}: invalid ELF header")
    assert os.getcwd() == cwd
    with open_plant(good, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface=interface) as third:
        got = third.step(0.0, 0.1, (100.0, 0.0, 0.0))
        np.testing.assert_allclose(got, first_step(interface), rtol=0, atol=1e-12)
    assert os.getcwd() == cwd


def first_step(interface: str) -> np.ndarray:
    """Eq. 5 from rest over 0.1 s with tau_u = 100 N: one RK4 step (model exchange), or the ten
    of doStep at the default cs_max_step = 0.01 s."""
    inner = 1 if interface == "me" else 10
    x, tau = np.zeros(6), np.array([100.0, 0.0, 0.0])
    for _ in range(inner):
        x = rk4(lambda s: Vessel().rhs(s, tau), x, 0.1 / inner)
    return x
