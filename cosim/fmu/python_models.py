"""Build the project's Python FMUs: fmus/<name>/<name>.py packaged with pythonfmu.

A Python model is one pythonfmu `Fmi2Slave` subclass in `fmus/<name>/<name>.py`; pythonfmu
turns it into an FMI 2.0 co-simulation FMU whose binary hosts the Python code (the model runs
in the interpreter of the process that loads it). Such a model is independent of the C
toolchain of `cosim.fmu.build`, with its own names and conventions.

pythonfmu stamps every build with a fresh GUID and date, so the cache key is a digest of what
shapes the FMU (the script, the pythonfmu version, this builder), stored in the archive as
`DIGEST_MEMBER`: `ensure_python_fmu` rebuilds exactly when that digest is not the current one.
Builds of one model are serialised across processes by a lock file beside the target, and the
finished archive is moved into place with os.replace, so no reader sees a half-written file.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path

from cosim.errors import FmuError
from cosim.fmu.build import exclusive_build
from cosim.locations import FMU_SOURCES, build_dir

# Every folder of fmus/ holding a script of its own name is a Python model.
PYTHON_MODELS: tuple[str, ...] = tuple(
    sorted(entry.name for entry in FMU_SOURCES.iterdir() if (entry / f"{entry.name}.py").is_file())
)
FMI_VERSION = 2  # pythonfmu writes FMI 2.0 co-simulation FMUs only
DIGEST_MEMBER = "resources/cosim-source-digest.txt"
BUILD_TIMEOUT = 120.0  # s


def _check_model(name: str) -> None:
    if name not in PYTHON_MODELS:
        raise FmuError(f"unknown Python FMU model {name!r}: expected one of {', '.join(PYTHON_MODELS)}")


def script_path(name: str) -> Path:
    return FMU_SOURCES / name / f"{name}.py"


def _pythonfmu_version() -> str:
    try:
        return metadata.version("pythonfmu")
    except metadata.PackageNotFoundError:
        raise FmuError(
            f"pythonfmu is not installed, and the Python FMU models ({', '.join(PYTHON_MODELS)}) are built "
            "with it: pip install pythonfmu"
        ) from None


def source_digest(name: str) -> str:
    """SHA-256 over the model's script, the pythonfmu version that packages it and this builder."""
    _check_model(name)
    digest = hashlib.sha256(f"{name}\0pythonfmu {_pythonfmu_version()}\0".encode())
    for path in (script_path(name), Path(__file__).resolve()):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def digest_of(fmu: Path) -> str | None:
    """The source digest recorded in an FMU built here, or None if missing or unreadable."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            return archive.read(DIGEST_MEMBER).decode("ascii").strip()
    except (OSError, KeyError, UnicodeDecodeError, zipfile.BadZipFile):
        return None


def python_fmu_path(name: str, out_dir: Path | None = None) -> Path:
    return (out_dir or build_dir() / "fmus") / f"{name}-fmi{FMI_VERSION}.fmu"


def _run_pythonfmu(name: str, staged: Path, work: Path) -> None:
    """pythonfmu's own command, in a child process: the build imports and instantiates the
    model's module, which must not land in this process's modules and path."""
    command = [sys.executable, "-m", "pythonfmu", "build", "--file", str(script_path(name)), "--dest", str(staged)]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")  # no __pycache__ in fmus/
    try:
        result = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT)
    except (OSError, subprocess.TimeoutExpired) as error:
        raise FmuError(f"cannot run pythonfmu to build Python FMU {name}: {error}") from error
    if result.returncode != 0 or not staged.is_file():
        lines = [line.strip() for line in (result.stderr or result.stdout).splitlines() if line.strip()]
        reason = lines[-1] if lines else f"exit status {result.returncode}, no FMU written"
        raise FmuError(f"building Python FMU {name} with pythonfmu failed: {reason}")


def build_python_fmu(name: str, out_dir: Path | None = None, force: bool = False) -> Path:
    """Package fmus/<name>/<name>.py with pythonfmu; skipped when an up-to-date FMU exists, unless `force`."""
    _check_model(name)
    digest = source_digest(name)
    target = python_fmu_path(name, out_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    with exclusive_build(target):
        if not force and digest_of(target) == digest:
            return target
        with tempfile.TemporaryDirectory(prefix=f".{name}-fmi{FMI_VERSION}-", dir=target.parent) as scratch:
            work = Path(scratch)
            staged = work / target.name
            _run_pythonfmu(name, staged, work)
            with zipfile.ZipFile(staged, "a", compression=zipfile.ZIP_DEFLATED) as archive:
                archive.writestr(DIGEST_MEMBER, digest + "\n")
            os.replace(staged, target)
    return target


def ensure_python_fmu(name: str) -> Path:
    """The cached FMU of Python model `name` under build_dir()/fmus, rebuilt first if its source
    (or pythonfmu) changed since it was built."""
    return build_python_fmu(name)
