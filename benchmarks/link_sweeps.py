"""Where cooperation breaks over lossy, bursty and late links, per neighbour-data policy: the
shipped link batches, timed, tabled and drawn.

Runs `cosim batch FILE --workers N` for configs/batches/link_loss.yaml, link_burst.yaml,
link_delay.yaml (each under hold, predict and event-triggered sending) and link_event.yaml
(the event threshold and heartbeat), the paper's fleet and the 8-vessel ring, 300 s each;
prints each batch's wall time, then one line per case from its results.csv: final and peak
|theta|, the time from which the fleet stays converged (|z1| < 0.5 m, |zeta| < 0.01 m/s,
|theta| < 0.05), per directed edge the messages sent and delivered per second (mean over the
edges) and the mean age of the value the receiver used (ticks). The batches' own plots (every
metric against every axis) are in runs/batches/<name>/plots/. `--figure PNG` draws the
README's comparison of the policies from the loss and delay batches.

A batch resumes: cases already in its output folder are not run again, and the wall time then
covers only the rest (`--fresh` gives each batch an empty folder under the system's temp
directory instead, so the time is the whole batch's; its plots are then there).

    python benchmarks/link_sweeps.py [--workers 2] [--fresh] [--only link_loss ...] [--table-only]
                                     [--figure configs/figures/link-policies.png]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cosim.batch.loading import load_batch
from cosim.locations import CONFIGS

BATCHES = ("link_loss", "link_burst", "link_delay", "link_event")
POLICY = "controller.neighbour_data"
POLICIES = ("hold", "predict", "event")
STEP = 0.1  # s, both fleets' time.step: ticks of delay to seconds


def edge_columns(table: pd.DataFrame, suffix: str) -> list[str]:
    return [c for c in table.columns if c.startswith("link.") and c.endswith(suffix)]


def print_table(table: pd.DataFrame, axes: list[str]) -> None:
    age = edge_columns(table, ".mean_age")
    swept = [a for a in axes if a != "base"]
    print(f"  {'fleet':8s} " + " ".join(f"{a.rsplit('.', 1)[-1]:>14s}" for a in swept)
          + "  theta final  theta peak  converged from  sent/s/edge  delivered/s/edge  mean age")
    for _, row in table.iterrows():
        fleet = Path(str(row["base"])).stem
        if row["status"] != "ok":
            print(f"  {fleet:8s} " + " ".join(f"{row[a]!s:>14s}" for a in swept) + f"  failed: {row['error']}")
            continue
        # columns of edges not in this fleet are empty (another base's edges)
        mean_age = row[age].dropna().mean()
        converge = row["time_to_converge"]
        print(
            f"  {fleet:8s} " + " ".join(f"{row[a]!s:>14s}" for a in swept)
            + f"  {row['theta_final']:11.4f}  {row['theta_peak']:10.3f}  "
            + (f"{converge:12.1f} s" if pd.notna(converge) else f"{'never':>14s}")
            + f"  {row['link_sent_rate']:11.2f}  {row['link_delivered_rate']:16.2f}  {mean_age:8.2f}"
        )


def _converge_or_never(rows: pd.DataFrame) -> pd.Series:
    """Time to converge, a run that never converged (or failed) drawn at the run's length."""
    return rows["time_to_converge"].where(rows["status"] == "ok").fillna(rows["duration"].max())


def draw_policies(loss: pd.DataFrame, delay: pd.DataFrame, out: Path) -> Path:
    """Time to converge against loss and delay, and messages delivered per second per edge
    against loss, per policy (colour) and fleet (solid: the paper's, dashed: the ring); a run
    that never converged (or failed) sits at the top, the run's length."""
    figure = Figure(figsize=(11, 3.3), layout="constrained")
    panels = figure.subplots(1, 3)
    never = loss["duration"].max()
    for colour, policy in enumerate(POLICIES):
        for fleet, style in (("paper", "-"), ("ring8", "--")):
            label = f"{policy}, {fleet}"
            rows = loss[(loss[POLICY] == policy) & (loss["base"].str.contains(fleet))].sort_values("links.default.loss.p")
            percent = 100 * rows["links.default.loss.p"]
            panels[0].plot(percent, _converge_or_never(rows), style, marker="o", ms=3, color=f"C{colour}", label=label)
            panels[2].plot(percent, rows["link_delivered_rate"], style, marker="o", ms=3, color=f"C{colour}")
            late = delay[(delay[POLICY] == policy) & (delay["base"].str.contains(fleet))]
            seconds = (STEP * (late["links.default.delay.ticks"] + late["links.default.delay.jitter_ticks"] / 2)).sort_values()
            panels[1].plot(seconds, _converge_or_never(late.loc[seconds.index]), style, marker="o", ms=3,
                           color=f"C{colour}")
    panels[0].set(xlabel="Bernoulli loss on every edge (%)", ylabel="converged from (s); top: never")
    panels[1].set(xlabel="mean delay on every edge (s): fixed + U{0..jitter}", ylabel="converged from (s); top: never")
    panels[2].set(xlabel="Bernoulli loss on every edge (%)", ylabel="delivered messages / s / edge", yscale="log")
    panels[2].set_title("sent: 10 (hold, predict), 0.5-0.6 (event)", fontsize="small")
    for ax in panels[:2]:
        ax.axhline(never, color="0.6", lw=0.8)
    for ax in panels:
        ax.grid(True, alpha=0.3)
    figure.legend(*panels[0].get_legend_handles_labels(), loc="outside right upper", fontsize="small")
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(figure)
    figure.savefig(out, dpi=90)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--fresh", action="store_true", help="run every case, in a temporary output folder")
    parser.add_argument("--only", nargs="+", choices=BATCHES, default=list(BATCHES))
    parser.add_argument("--table-only", action="store_true", help="print the tables of batches already run")
    parser.add_argument("--figure", type=Path, help="draw the policies' comparison (needs link_loss and link_delay)")
    args = parser.parse_args()
    tables: dict[str, pd.DataFrame] = {}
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
            tables[name] = pd.read_csv(output / "results.csv")
            print_table(tables[name], batch.axes)
    if args.figure is not None:
        print(f"figure: {draw_policies(tables['link_loss'], tables['link_delay'], args.figure)}")


if __name__ == "__main__":
    main()
