"""Batches: a base scenario swept along axes, each case run in parallel (a spawned process
pool here, or a Dask cluster), results gathered in one table with comparison plots.

`load_batch` reads and checks a batch file into its cases; `run_batch` runs those not yet
done and writes ``results.csv``, ``results.parquet``, ``cases/<case_id>.{mcap,json}`` and
``plots/*.png`` under the batch's output folder.

The names are loaded on first use: every `cosim` command (each agent process among them)
registers the batch verb, and should not pay for pandas and Dask to do so.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOME = {
    "Case": "cosim.batch.cases",
    "Batch": "cosim.batch.loading",
    "load_batch": "cosim.batch.loading",
    "BatchResult": "cosim.batch.runner",
    "run_batch": "cosim.batch.runner",
}

__all__ = list(_HOME)


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_HOME[name]), name)
