"""Run a batch: skip the cases already done, run the rest where asked, keep the table current."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from cosim.batch.cases import Case
from cosim.batch.executors import WorkerPool, run_on_dask, run_on_pool
from cosim.batch.loading import Batch
from cosim.batch.results import (
    case_log,
    read_record,
    results_table,
    write_record,
    write_table,
)
from cosim.batch.worker import OK, CaseOutcome, CaseTask
from cosim.errors import ConfigError

#: s: while cases run, the results table is rewritten at most this often (and once at the end);
#: each case's record is written the moment it finishes.
TABLE_INTERVAL = 1.0


@dataclass
class BatchResult:
    output: Path
    table: pd.DataFrame  # every case of the batch that has a record, in case order
    table_files: tuple[Path, Path]  # results.csv, results.parquet
    ran: list[str]  # case ids run this time, in the order they finished
    skipped: list[str]  # case ids that had finished ok before
    failed: list[str]  # case ids run this time that failed
    plots: list[Path] = field(default_factory=list)


def select_cases(batch: Batch, spec: str) -> list[int]:
    """Case indices from "0:4,7" (Python slices, end excluded, and single indices)."""
    count = len(batch.cases)
    chosen: list[int] = []
    for part in spec.split(","):
        try:
            if ":" in part:
                start, _, stop = part.partition(":")
                chosen.extend(range(count)[slice(int(start) if start else None, int(stop) if stop else None)])
            elif int(part) in range(count):
                chosen.append(int(part))
            else:
                raise ValueError
        except ValueError:
            raise ConfigError(
                f"--cases {spec}: expected case indices 0..{count - 1} or slices like 0:4, got {part!r}"
            ) from None
    return sorted(set(chosen))


def default_workers(batch: Batch) -> int:
    return batch.spec.workers or os.cpu_count() or 1


def run_batch(
    batch: Batch,
    *,
    output: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    cases: Sequence[int] | None = None,
    plots: bool = True,
    console: Console | None = None,
    pool: WorkerPool | None = None,
) -> BatchResult:
    """Run the cases of `batch` (all, or the indices `cases`) that have no successful record
    yet: on a spawned process pool of `workers` processes (default: the batch's `workers`,
    else every core) started for this batch, on `pool` (a `WorkerPool` kept for one batch
    after another, whose workers have started already), or on the Dask cluster whose scheduler
    is at `scheduler`.

    Worker processes are spawned, so a script calling this needs the usual
    ``if __name__ == "__main__":`` guard (each worker imports the script's module)."""
    if sum(option is not None for option in (workers, scheduler, pool)) > 1:
        raise ValueError("give at most one of workers, scheduler and pool")
    console = console or Console(stderr=True)
    output = Path(output) if output is not None else batch.default_output()
    chosen = list(batch.cases) if cases is None else [batch.cases[i] for i in cases]
    outcomes: dict[str, CaseOutcome] = {}
    for case in batch.cases:
        record = read_record(output, case.case_id)
        if record is not None:
            outcomes[case.case_id] = record
    skipped = [case for case in chosen if case.case_id in outcomes and outcomes[case.case_id].status == OK]
    for case in skipped:
        console.print(f"[dim]case {case.index} ({case.case_id}) skipped: finished before[/]")
    done_ids = {case.case_id for case in skipped}
    todo = [case for case in chosen if case.case_id not in done_ids]
    ran: list[str] = []
    if todo:
        runs = pool.workers if pool is not None else min(workers or default_workers(batch), len(todo))
        ran = _run_cases(batch, todo, output, outcomes, console, scheduler=scheduler, workers=runs, pool=pool)
    table = results_table(batch.cases, batch.axes, outcomes)
    result = BatchResult(
        output, table, write_table(table, output), ran=ran,
        skipped=[case.case_id for case in skipped],
        failed=[case_id for case_id in ran if outcomes[case_id].status != OK],
    )
    if plots:
        from cosim.batch.plots import plot_batch  # lazy: matplotlib only when plots are asked for

        result.plots = plot_batch(table, batch, output / "plots")
    return result


def _run_cases(
    batch: Batch, todo: list[Case], output: Path, outcomes: dict[str, CaseOutcome],
    console: Console, *, scheduler: str | None, workers: int, pool: WorkerPool | None,
) -> list[str]:
    """Run `todo`, recording each outcome (in `outcomes` and on disk) as it arrives; the ids
    of the cases run, in the order they finished."""
    by_id = {case.case_id: case for case in todo}
    # On this machine a case runs where `cosim run` would, here; a cluster's workers stay where they are.
    workdir = None if scheduler else os.getcwd()
    tasks = [
        CaseTask(
            case.case_id, str(case.scenario_file), case.overrides, str(case_log(output, case.case_id).absolute()),
            workdir,
        )
        for case in todo
    ]
    where = f"Dask scheduler {scheduler}" if scheduler else f"{workers} worker process{'es' * (workers > 1)}"
    console.print(f"batch {batch.name}: {len(todo)} case{'s' * (len(todo) > 1)} to run on {where}")
    if scheduler:
        stream = run_on_dask(tasks, scheduler)
    else:
        stream = pool.run(tasks) if pool is not None else run_on_pool(tasks, workers)
    progress = Progress(
        TextColumn(f"[bold]{batch.name}[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("cases"),
        TextColumn("{task.fields[failures]} failed"), TimeElapsedColumn(), TimeRemainingColumn(),
        console=console,
    )
    ran: list[str] = []
    failures = 0
    table_written = -math.inf
    with progress, closing(stream):
        bar = progress.add_task("cases", total=len(todo), failures=0)
        for outcome in stream:
            case = by_id[outcome.case_id]
            write_record(output, case, outcome)
            outcomes[case.case_id] = outcome
            ran.append(case.case_id)
            if outcome.status != OK:
                failures += 1
                progress.console.print(f"[red]case {case.index} ({case.case_id}) failed:[/] {outcome.error}")
            if time.monotonic() - table_written >= TABLE_INTERVAL:  # run_batch writes the last one
                write_table(results_table(batch.cases, batch.axes, outcomes), output)
                table_written = time.monotonic()
            progress.update(bar, advance=1, failures=failures)
    return ran
