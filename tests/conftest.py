"""Shared fixtures. The project's FMUs are built once per checkout (cached under build/)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.fmu.build import ensure_fmu


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmi_version(request: pytest.FixtureRequest) -> int:
    """Runs a test once per FMI version."""
    return request.param


@pytest.fixture
def vessel_fmu(fmi_version: int) -> Path:
    """The project's 3-DOF vessel FMU (model exchange and co-simulation in one file)."""
    return ensure_fmu("vessel3dof", fmi_version)


@pytest.fixture
def ball_fmu(fmi_version: int) -> Path:
    """The bouncing ball FMU (model exchange only): state, time and event-iteration events."""
    return ensure_fmu("bouncing_ball", fmi_version)
