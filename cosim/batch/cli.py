"""`cosim batch FILE`: run every case of a batch file, resumably, and tabulate the results."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from cosim.batch.loading import load_batch


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "batch",
        help="run a batch of scenario cases in parallel (resumable) and tabulate the results",
        description="Run every case of a batch file that has not finished yet, on a process "
        "pool of this machine or on a Dask cluster, and write results.csv, results.parquet "
        "and comparison plots to the batch's output folder.",
    )
    parser.add_argument("file", type=Path, help="batch YAML file")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive, metavar="N",
                       help="worker processes on this machine (default: the batch's workers, else every core)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask cluster of this scheduler, e.g. tcp://127.0.0.1:8786")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key in every case, e.g. --set time.duration=60 (repeatable)",
    )
    parser.add_argument("--output", type=Path, metavar="DIR", help="output folder (default: the batch's output)")
    parser.add_argument("--cases", metavar="SPEC", help="run only these case indices, e.g. 0:4,7")
    parser.add_argument("--no-plots", action="store_true", help="skip the comparison plots")
    parser.set_defaults(handler=batch_command)


def batch_command(args: argparse.Namespace) -> int:
    from cosim.batch.runner import (  # lazy: pandas and Dask, only when a batch runs
        run_batch,
        select_cases,
    )

    console = Console(stderr=True)
    batch = load_batch(args.file, args.overrides)
    result = run_batch(
        batch, output=args.output, workers=args.workers, scheduler=args.scheduler,
        cases=select_cases(batch, args.cases) if args.cases else None,
        plots=not args.no_plots, console=console,
    )
    ok = len(result.ran) - len(result.failed)
    console.print(
        f"batch {batch.name}: {ok} ran ok, {len(result.failed)} failed, {len(result.skipped)} skipped"
    )
    for path in (*result.table_files, *result.plots):
        console.print(f"  {path}")
    return 1 if result.failed else 0
