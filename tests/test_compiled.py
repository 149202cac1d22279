"""The compiled control law: the install compiles it, it gives the bits of its source, and a
source edited since the build runs as source instead of the stale extension."""

from __future__ import annotations

import importlib.machinery
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import agents
import agents.cpf.law
from agents.compiled import FROM_SOURCE_VARIABLE, compiled_sources

ROOT = Path(__file__).resolve().parent.parent
EXTENSION = importlib.machinery.EXTENSION_SUFFIXES[0]

# The paper's scenario for 60 s, its records printed as hex per topic: the same program with
# the compiled modules and from source.
RECORDS_OF_A_RUN = textwrap.dedent(
    """
    import hashlib, sys
    from pathlib import Path
    import agents.cpf.law
    from cosim.config.loading import load_scenario
    from cosim.log.reader import load_run
    from cosim.run import run_scenario
    log = Path(sys.argv[1])
    scenario = load_scenario(Path(sys.argv[2]), ["time.duration=60"])
    run_scenario(scenario, run_id="compiled-check", log_path=log, figures=False)
    run = load_run(log)
    print(agents.cpf.law.__file__)
    for vessel in run.vessel_ids:
        for name, values in sorted(run.vessels[vessel].items()):
            print(vessel, name, hashlib.sha256(values.tobytes()).hexdigest())
    """
)


def _records(tmp_path: Path, name: str, from_source: bool) -> tuple[str, list[str]]:
    env = {key: value for key, value in os.environ.items() if key != FROM_SOURCE_VARIABLE}
    if from_source:
        env[FROM_SOURCE_VARIABLE] = "1"
    result = subprocess.run(
        [sys.executable, "-c", RECORDS_OF_A_RUN, str(tmp_path / name), str(ROOT / "configs" / "paper.yaml")],
        capture_output=True, text=True, env=env, timeout=120, check=True,
    )
    module_file, *lines = result.stdout.splitlines()
    return module_file, lines


def test_the_install_compiled_the_law() -> None:
    sources = compiled_sources(Path(agents.__file__).parent, "agents")
    assert {"agents.cpf.law", "agents.cpf.controller", "agents.paths", "agents.vessel_agent"} <= set(sources)
    if agents.cpf.law.__file__.endswith(".py"):
        pytest.skip("agents runs from source here (edited since `pip install -e .`, or AGENTS_FROM_SOURCE=1)")
    assert agents.cpf.law.__file__.endswith(EXTENSION)


def test_the_compiled_law_gives_the_bits_of_its_source(tmp_path: Path) -> None:
    compiled_file, compiled = _records(tmp_path, "compiled.mcap", from_source=False)
    source_file, from_source = _records(tmp_path, "source.mcap", from_source=True)
    assert source_file.endswith("law.py")
    assert len(compiled) >= 3 * 15 and compiled == from_source
    if compiled_file.endswith(".py"):
        pytest.skip("agents runs from source here: both runs were interpreted")


def test_a_source_newer_than_its_extension_runs_as_source(tmp_path: Path) -> None:
    package = tmp_path / "lawpkg"
    package.mkdir()
    (package / "__init__.py").write_text(
        "from agents.compiled import prefer_current_source\nprefer_current_source(__name__, __file__)\n"
    )
    (package / "gain.py").write_text("K = 2.5\n")
    stale = package / f"gain{EXTENSION}"
    stale.write_bytes(b"not a library: built before the edit")
    os.utime(stale, (1_000_000_000, 1_000_000_000))
    result = subprocess.run(
        [sys.executable, "-c", "import lawpkg.gain as g; print(g.K, g.__file__)"],
        capture_output=True, text=True, cwd=tmp_path, timeout=60,
        env={**os.environ, "PYTHONPATH": os.pathsep.join((str(tmp_path), str(ROOT)))},
    )
    assert result.returncode == 0, result.stderr
    value, module_file = result.stdout.split()
    assert float(value) == 2.5 and module_file == str(package / "gain.py")
    assert "lawpkg.gain: source changed since compiled" in result.stderr
    assert "`pip install -e .` compiles it again" in result.stderr


def test_a_current_extension_is_the_one_loaded(tmp_path: Path) -> None:
    """The opposite case: an extension newer than its source is what Python imports (here a
    broken one, so the import fails on it rather than quietly reading the source)."""
    package = tmp_path / "lawpkg"
    package.mkdir()
    (package / "__init__.py").write_text(
        "from agents.compiled import prefer_current_source\nprefer_current_source(__name__, __file__)\n"
    )
    source = package / "gain.py"
    source.write_text("K = 2.5\n")
    os.utime(source, (1_000_000_000, 1_000_000_000))
    (package / f"gain{EXTENSION}").write_bytes(b"not a library")
    result = subprocess.run(
        [sys.executable, "-c", "import lawpkg.gain"],
        capture_output=True, text=True, cwd=tmp_path, timeout=60,
        env={**os.environ, "PYTHONPATH": os.pathsep.join((str(tmp_path), str(ROOT)))},
    )
    assert result.returncode != 0 and "ImportError" in result.stderr
