"""The `cosim` entry point as every process sees it, agents included."""

from __future__ import annotations

import subprocess
import sys


def test_parsing_the_command_line_loads_no_batch_machinery() -> None:
    """Each `cosim agent` process parses the full CLI: pandas and Dask must wait for a batch."""
    probe = (
        "import sys; from cosim.cli import build_parser; build_parser(); "
        "print(sorted(m for m in ('pandas', 'dask', 'distributed', 'matplotlib') if m in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=True)
    assert loaded.stdout.strip() == "[]"


def test_the_batch_package_still_offers_its_names() -> None:
    from cosim import batch

    assert callable(batch.run_batch) and callable(batch.load_batch)
    assert batch.Case.__module__ == "cosim.batch.cases"
