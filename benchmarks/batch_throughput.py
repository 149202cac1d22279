"""Batch throughput: cases per minute of short paper-like runs, on 1 worker and on 2.

The batch: the paper's example for 30 s of simulated time (300 steps), eight cases that
differ only in the seed (the signs of the initial estimate errors), so every case costs
the same. Each worker count runs the whole batch from an empty output folder, pool start-up
(spawned interpreters importing the project) and table writes included, because that is
what a user waits for. Baseline, timed in the same run: the one-worker rate. Parallel
efficiency = rate(2) / (2 x rate(1)); 1.0 would be perfect scaling. On a machine whose
cores are busy with other work the figure says more about that work than about the pool.

    python benchmarks/batch_throughput.py [--cases 8] [--duration 30]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from rich.console import Console

from cosim.batch.loading import load_batch
from cosim.batch.runner import run_batch
from cosim.locations import CONFIGS

WORKER_COUNTS = (1, 2)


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


def cases_per_minute(batch_file: Path, output: Path, workers: int) -> tuple[float, float]:
    """(cases per minute, mean wall time of one case in its worker, s)."""
    batch = load_batch(batch_file)
    started = time.perf_counter()
    result = run_batch(batch, output=output, workers=workers, plots=False, console=Console(quiet=True))
    elapsed = time.perf_counter() - started
    if result.failed:
        raise SystemExit(f"{len(result.failed)} cases failed: {list(result.table['error'])}")
    return len(result.ran) / elapsed * 60.0, float(result.table["wall_time"].mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=8)
    parser.add_argument("--duration", type=float, default=30.0, help="simulated seconds per case")
    args = parser.parse_args()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"batch of {args.cases} paper-like cases, {args.duration:g} s simulated each; "
          f"{os.cpu_count()} cores, load average {load} before the runs")
    rates = {}
    with tempfile.TemporaryDirectory(prefix="cosim-batch-bench-") as scratch:
        folder = Path(scratch)
        batch_file = write_batch(folder, args.cases, args.duration)
        for workers in WORKER_COUNTS:
            rate, per_case = cases_per_minute(batch_file, folder / f"workers{workers}", workers)
            rates[workers] = rate
            print(f"  {workers} worker{'s' * (workers > 1)}: {rate:7.1f} cases/min"
                  f"  (one case: {per_case:.2f} s in its worker)")
    efficiency = rates[2] / (2 * rates[1])
    print(f"speed-up 2 vs 1 worker: {rates[2] / rates[1]:.2f}x;  parallel efficiency: {efficiency:.2f}")


if __name__ == "__main__":
    main()
