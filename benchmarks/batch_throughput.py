"""Batch throughput: cases per minute of short paper-like runs, on 1 worker and on 2.

The batch: the paper's example for 30 s of simulated time (300 steps), eight cases that
differ only in the seed (the signs of the initial estimate errors), so every case costs
the same. Each batch runs from an empty output folder, table writes included, two ways:

- per batch: as `cosim batch` runs it, on a pool started for the batch and closed after it,
  its start-up (spawned interpreters importing the project) included, because that is what a
  user waits for;
- warm pool: on a `WorkerPool` that has served a batch before (`run_batch(..., pool=pool)`),
  as a script or notebook running batch after batch would: the workers' start-up is paid once.

Baseline, timed in the same run: the one-worker rate per batch. Parallel efficiency =
rate(2) / (2 x rate(1)); 1.0 would be perfect scaling. Every figure is the median of
`--repeat` rounds (the range beside it); on a machine whose cores are busy with other work
they say more about that work than about the pool.

    python benchmarks/batch_throughput.py [--cases 8] [--duration 30] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from rich.console import Console

from cosim.batch.executors import WorkerPool
from cosim.batch.loading import load_batch
from cosim.batch.runner import run_batch
from cosim.locations import CONFIGS

WORKER_COUNTS = (1, 2)
QUIET = Console(quiet=True)


def write_batch(folder: Path, cases: int, duration: float) -> Path:
    path = folder / "throughput.yaml"
    seeds = ", ".join(str(seed) for seed in range(1, cases + 1))
    path.write_text(
        "name: throughput\n"
        f"base: {CONFIGS / 'paper.yaml'}\n"
        f"set: {{time.duration: {duration}}}\n"
        f"sweep:\n  grid: {{seed: [{seeds}]}}\n"
    )
    return path


def cases_per_minute(batch_file: Path, output: Path, **where) -> tuple[float, float]:
    """(cases per minute, mean wall time of one case in its worker, s)."""
    batch = load_batch(batch_file)
    started = time.perf_counter()
    result = run_batch(batch, output=output, plots=False, console=QUIET, **where)
    elapsed = time.perf_counter() - started
    if result.failed:
        raise SystemExit(f"{len(result.failed)} cases failed: {list(result.table['error'])}")
    return len(result.ran) / elapsed * 60.0, float(result.table["wall_time"].mean())


def summary(values: list[float]) -> str:
    return f"{statistics.median(values):7.1f} cases/min ({min(values):.0f}-{max(values):.0f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=8)
    parser.add_argument("--duration", type=float, default=30.0, help="simulated seconds per case")
    parser.add_argument("--repeat", type=int, default=3, help="rounds; the median is printed")
    args = parser.parse_args()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"batch of {args.cases} paper-like cases, {args.duration:g} s simulated each, {args.repeat} rounds; "
          f"{os.cpu_count()} cores, load average {load} before the runs")
    rates: dict[tuple[str, int], list[float]] = {}
    per_case: dict[tuple[str, int], list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="cosim-batch-bench-") as scratch:
        folder = Path(scratch)
        batch_file = write_batch(folder, args.cases, args.duration)
        pools = {workers: WorkerPool(workers) for workers in WORKER_COUNTS}
        try:
            for workers, pool in pools.items():  # each pool serves one batch before it is timed
                cases_per_minute(batch_file, folder / f"first-{workers}", pool=pool)
            for round_ in range(args.repeat):
                for workers in WORKER_COUNTS:
                    for way, where in (("per batch", {"workers": workers}), ("warm pool", {"pool": pools[workers]})):
                        rate, case = cases_per_minute(batch_file, folder / f"{way}-{workers}-{round_}".replace(" ", "-"), **where)
                        rates.setdefault((way, workers), []).append(rate)
                        per_case.setdefault((way, workers), []).append(case)
        finally:
            for pool in pools.values():
                pool.close()
    for way in ("per batch", "warm pool"):
        for workers in WORKER_COUNTS:
            print(f"  {way}, {workers} worker{'s' * (workers > 1)}: {summary(rates[way, workers])}"
                  f"  (one case: {statistics.median(per_case[way, workers]):.2f} s in its worker)")
        one, two = (statistics.median(rates[way, n]) for n in WORKER_COUNTS)
        print(f"  {way}: speed-up 2 vs 1 worker {two / one:.2f}x; parallel efficiency {two / (2 * one):.2f}")
    base = statistics.median(rates["per batch", 1])
    print(f"  warm pool against per batch: {statistics.median(rates['warm pool', 1]) / base:.2f}x (1 worker), "
          f"{statistics.median(rates['warm pool', 2]) / statistics.median(rates['per batch', 2]):.2f}x (2 workers)")


if __name__ == "__main__":
    main()
