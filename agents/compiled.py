"""Compiled modules that never hide their source: what `pip install` compiled (mypyc) runs
compiled only while it is the source as it is now.

An engineer edits a control law and runs it again: without this the import system would keep
loading the extension compiled from the old text, and the edit would silently do nothing. So
a package calls `prefer_current_source` from its `__init__`: when any of its compiled modules
is older than its `.py` file (by more than an install takes), or `AGENTS_FROM_SOURCE=1` is set
(to step through a law in a debugger), every compiled module of that package is loaded from
source instead, with one warning for an edit. All of them, because compiled modules check the
classes they are given against each other's compiled classes.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
import warnings
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from pathlib import Path
from types import ModuleType

FROM_SOURCE_VARIABLE = "AGENTS_FROM_SOURCE"


# How much newer than its extension a source must be to count as edited: a wheel's install
# writes a module's files in no set order, within a second or so.
EDITED_AFTER = 10.0  # s


class CompiledSourceWarning(UserWarning):
    """A compiled module is older than its source, which runs instead (slower)."""


def compiled_sources(package_dir: Path, package: str) -> dict[str, Path]:
    """Module name -> source file, for every module of the package with a compiled extension
    beside its `.py` file."""
    found = {}
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        for extension in package_dir.rglob(f"*{suffix}"):
            source = extension.with_name(extension.name[: -len(suffix)] + ".py")
            if source.is_file():
                parts = source.relative_to(package_dir).with_suffix("").parts
                found[".".join((package, *parts))] = source
    return found


def _is_stale(source: Path) -> bool:
    built = [
        source.with_name(source.stem + suffix)
        for suffix in importlib.machinery.EXTENSION_SUFFIXES
        if source.with_name(source.stem + suffix).is_file()
    ]
    return any(extension.stat().st_mtime + EDITED_AFTER < source.stat().st_mtime for extension in built)


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Finds the given modules as source files, ahead of the extension modules beside them."""

    def __init__(self, sources: dict[str, Path]) -> None:
        self.sources = sources

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        source = self.sources.get(fullname)
        return None if source is None else importlib.util.spec_from_file_location(fullname, source)


def prefer_current_source(package: str, package_file: str) -> None:
    """Run the package's compiled modules from source if any is stale or the variable asks so."""
    sources = compiled_sources(Path(package_file).parent, package)
    if not sources:
        return
    stale = sorted(name for name, source in sources.items() if _is_stale(source))
    if not stale and os.environ.get(FROM_SOURCE_VARIABLE) != "1":
        return
    sys.meta_path.insert(0, _SourceFinder(sources))
    if stale:
        warnings.warn(
            f"{', '.join(stale)}: source changed since compiled; the package {package} runs from"
            " source (slower) until `pip install -e .` compiles it again",
            CompiledSourceWarning,
            stacklevel=3,
        )
