"""Shared fixtures. The project's FMUs are built once per checkout (cached under build/)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.cli import end_process, teardown_is_unsafe
from cosim.fmu.build import ensure_fmu


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    session.config.stash[_EXIT_STATUS] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """End the test process as the `cosim` command ends: a test that ran a PythonFMU in
    process leaves its instance unfreed, and the interpreter's teardown is then unsafe."""
    if teardown_is_unsafe():
        end_process(config.stash.get(_EXIT_STATUS, 0))


_EXIT_STATUS = pytest.StashKey[int]()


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


PAPER_SCENARIO = Path(__file__).resolve().parent.parent / "configs" / "paper.yaml"


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory: pytest.TempPathFactory):
    """The paper's full scenario (600 s) run once in-process: the reference of several tests."""
    from cosim.config.loading import load_scenario
    from cosim.log.reader import load_run
    from cosim.run import run_scenario

    log_path = tmp_path_factory.mktemp("paper") / "paper.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO), run_id="paper-reference", log_path=log_path, figures=False)
    return load_run(log_path)
