"""Where cooperation breaks over lossy, bursty and late links: the shipped link batches, timed.

Runs `cosim batch FILE --workers N` for configs/batches/link_loss.yaml, link_burst.yaml and
link_delay.yaml (the paper's fleet and the 8-vessel ring, 300 s each), prints each batch's
wall time, then one line per case from its results.csv: final and peak |theta|, the time
from which the fleet stays converged (|z1| < 0.5 m, |zeta| < 0.01 m/s, |theta| < 0.05), and
per directed edge the messages delivered per second (mean over the edges) and the mean age of
the value the receiver used (ticks). The batches' own plots are in runs/batches/<name>/plots/.

A batch resumes: cases already in its output folder are not run again, and the wall time then
covers only the rest (`--fresh` gives each batch an empty folder under the system's temp
directory instead, so the time is the whole batch's; its plots are then there).

    python benchmarks/link_sweeps.py [--workers 2] [--fresh] [--only link_loss ...] [--table-only]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from cosim.batch.loading import load_batch
from cosim.locations import CONFIGS

BATCHES = ("link_loss", "link_burst", "link_delay")


def edge_columns(table: pd.DataFrame, suffix: str) -> list[str]:
    return [c for c in table.columns if c.startswith("link.") and c.endswith(suffix)]


def print_table(table: pd.DataFrame, axes: list[str]) -> None:
    delivered, age = edge_columns(table, ".delivered"), edge_columns(table, ".mean_age")
    swept = [a for a in axes if a != "base"]
    print(f"  {'fleet':8s} " + " ".join(f"{a.rsplit('.', 1)[-1]:>13s}" for a in swept)
          + "  theta final  theta peak  converged from  msg/s/edge  mean age")
    for _, row in table.iterrows():
        fleet = Path(str(row["base"])).stem
        if row["status"] != "ok":
            print(f"  {fleet:8s} " + " ".join(f"{row[a]!s:>13s}" for a in swept) + f"  failed: {row['error']}")
            continue
        # columns of edges not in this fleet are empty (another base's edges)
        rate = row[delivered].dropna().mean() / row["duration"]
        mean_age = row[age].dropna().mean()
        converge = row["time_to_converge"]
        print(
            f"  {fleet:8s} " + " ".join(f"{row[a]!s:>13s}" for a in swept)
            + f"  {row['theta_final']:11.4f}  {row['theta_peak']:10.3f}  "
            + (f"{converge:12.1f} s" if pd.notna(converge) else f"{'never':>14s}")
            + f"  {rate:10.2f}  {mean_age:8.2f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--fresh", action="store_true", help="run every case, in a temporary output folder")
    parser.add_argument("--only", nargs="+", choices=BATCHES, default=list(BATCHES))
    parser.add_argument("--table-only", action="store_true", help="print the tables of batches already run")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temporary:
        for name in args.only:
            file = CONFIGS / "batches" / f"{name}.yaml"
            batch = load_batch(file)
            output = Path(temporary) / batch.name if args.fresh else batch.default_output()
            if not args.table_only:
                started = time.perf_counter()
                subprocess.run(
                    [sys.executable, "-m", "cosim", "batch", str(file), "--workers", str(args.workers),
                     "--output", str(output)],
                    check=False, stdout=subprocess.DEVNULL,
                )
                print(f"{file.name}: {len(batch.cases)} cases, `cosim batch --workers {args.workers}` "
                      f"{time.perf_counter() - started:.1f} s wall")
            else:
                print(f"{file.name}: {len(batch.cases)} cases")
            table = pd.read_csv(output / "results.csv")
            print_table(table, batch.axes)


if __name__ == "__main__":
    main()
