"""Batches: a base scenario swept along axes, each case run in parallel (a spawned process
pool here, or a Dask cluster), results gathered in one table with comparison plots.

`loading.load_batch` reads and checks a batch file into its cases; `runner.run_batch` runs
those not yet done and writes ``results.csv``, ``results.parquet``,
``cases/<case_id>.{mcap,json}`` and ``plots/*.png`` under the batch's output folder.
"""
