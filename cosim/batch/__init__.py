"""Batches: a base scenario swept along axes, each case run in parallel (a spawned process
pool here, or a Dask cluster), results gathered in one table with comparison plots.

`load_batch` reads and checks a batch file into its cases; `run_batch` runs those not yet
done and writes ``results.csv``, ``results.parquet``, ``cases/<case_id>.{mcap,json}`` and
``plots/*.png`` under the batch's output folder.
"""

from cosim.batch.cases import Case
from cosim.batch.loading import Batch, load_batch
from cosim.batch.runner import BatchResult, run_batch

__all__ = ["Batch", "BatchResult", "Case", "load_batch", "run_batch"]
