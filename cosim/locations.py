"""Where the project's sources and build output live, so every module agrees."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
FMU_SOURCES = REPO_ROOT / "fmus"
CONFIGS = REPO_ROOT / "configs"


def build_dir() -> Path:
    """Build output (git-ignored); `COSIM_BUILD_DIR` moves it, e.g. for a read-only checkout."""
    override = os.environ.get("COSIM_BUILD_DIR")
    return Path(override) if override else REPO_ROOT / "build"
