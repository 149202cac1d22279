"""The `cosim` entry point as every process sees it, agents included."""

from __future__ import annotations

import subprocess
import sys


def test_parsing_the_command_line_loads_no_batch_machinery() -> None:
    """Each `cosim agent` process parses the full CLI: pandas and Dask wait for a batch,
    matplotlib for a figure, zenoh for a networked run."""
    probe = (
        "import sys; from cosim.cli import build_parser; build_parser(); "
        "print(sorted(m for m in ('pandas', 'dask', 'distributed', 'matplotlib', 'zenoh') if m in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=True)
    assert loaded.stdout.strip() == "[]"
