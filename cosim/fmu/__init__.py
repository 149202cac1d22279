"""The project's own FMUs: built from C sources in fmus/ on first use, cached under build/fmus."""

from cosim.fmu.build import MODELS, build_fmu, ensure_fmu

__all__ = ["MODELS", "build_fmu", "ensure_fmu"]
