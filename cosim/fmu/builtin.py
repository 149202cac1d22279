"""The project's own FMUs by name, whatever toolchain builds them: C models (`fmus/<model>/`
with a model.json, built by `build`) and Python models (`fmus/<model>/<model>.py`, packaged with
pythonfmu by `python_models`). A scenario names either as ``builtin:<model>``."""

from __future__ import annotations

from pathlib import Path

from cosim.errors import FmuError
from cosim.fmu.build import BUILTIN_MODELS, Interface, ensure_fmu, fmu_path, instantiation_token, token_of
from cosim.fmu.python_models import PYTHON_MODELS, digest_of, ensure_python_fmu, python_fmu_path
from cosim.fmu.python_models import source_digest as python_source_digest

BUILTIN_FMUS: tuple[str, ...] = tuple(sorted((*BUILTIN_MODELS, *PYTHON_MODELS)))


def builtin_fmu(model: str, fmi_version: int | None, interface: Interface) -> Path:
    """The FMU file of a builtin model, built from source on first use."""
    if model in PYTHON_MODELS:
        if (fmi_version or 2) != 2 or interface == "me":
            raise FmuError(
                f"builtin:{model}: a pythonfmu model is an FMI 2.0 co-simulation FMU "
                f"(set fmi_version: 2 and interface: cs), got FMI {fmi_version} {interface}"
            )
        return ensure_python_fmu(model)
    return ensure_fmu(model, fmi_version or 2, interface=interface)  # FMI 1: one FMU per interface


def builtin_fmu_is_current(model: str, fmi_version: int | None, interface: Interface) -> bool:
    """Whether the builtin model's FMU on disk is built from today's sources (no build needed)."""
    if model in PYTHON_MODELS:
        return digest_of(python_fmu_path(model)) == python_source_digest(model)
    version = fmi_version or 2
    return token_of(fmu_path(model, version, interface=interface)) == instantiation_token(model, version, interface)
