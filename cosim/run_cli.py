"""Verbs that run a scenario and read its log: `run`, `summarize`, `plot`."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from cosim.config import load_scenario
from cosim.log.reader import RunLog, load_run
from cosim.summary import THETA_TOLERANCE, Z1_TOLERANCE, ZETA_TOLERANCE, run_metrics

console = Console(stderr=True)


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set controller.gains.K2=150 (repeatable)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    run = subparsers.add_parser("run", help="run a scenario: log to MCAP, plot, summarise")
    add_scenario_arguments(run)
    run.add_argument("--transport", choices=("inprocess", "zenoh"), help="override transport.kind")
    run.add_argument("--run-id", help="run id (default: UTC time + random tag)")
    run.add_argument("--log", type=Path, help="MCAP file to write (default: the scenario's log.path)")
    run.add_argument("--no-figures", action="store_true", help="skip the trajectory and error figures")
    run.set_defaults(handler=run_command)

    summarize = subparsers.add_parser("summarize", help="print the summary table of a run log")
    summarize.add_argument("log", type=Path, help="MCAP run log")
    summarize.set_defaults(handler=summarize_command)

    plot = subparsers.add_parser("plot", help="draw the trajectory and error figures of a run log")
    plot.add_argument("log", type=Path, help="MCAP run log")
    plot.add_argument("--out", type=Path, help="folder for the PNGs (default: beside the log)")
    plot.set_defaults(handler=plot_command)


def run_command(args: argparse.Namespace) -> int:
    from cosim.run import run_scenario

    overrides = list(args.overrides)
    if args.transport:
        overrides.append(f"transport.kind={args.transport}")
    scenario = load_scenario(args.scenario, overrides)
    with Progress(
        TextColumn(f"[bold]{scenario.name}[/]"), BarColumn(), MofNCompleteColumn(),
        TextColumn("ticks"), TimeElapsedColumn(), TimeRemainingColumn(), console=console,
    ) as progress:
        task = progress.add_task("run", total=scenario.steps + 1)
        result = run_scenario(
            scenario, run_id=args.run_id, log_path=args.log,
            on_step=lambda tick: progress.update(task, completed=tick + 1),
            figures=False if args.no_figures else None,
        )
    print_summary(result.log, result.metrics)
    console.print(f"log: {result.log_path}  ({result.ticks} ticks in {result.wall_time:.1f} s)")
    for figure in result.figures:
        console.print(f"figure: {figure}")
    return 0


def print_summary(log: RunLog, metrics: dict[str, float]) -> None:
    table = Table(title=f"{log.run.get('scenario_name', '')} at t = {log.t[-1]:.1f} s")
    for column in ("vessel", "|z1| final (m)", "|z1| peak (m)", "zeta final (m/s)", "u_c hat", "v_c hat"):
        table.add_column(column, justify="right")
    for v in log.vessel_ids:
        table.add_row(
            v, f"{metrics[f'{v}.z1_final']:.4f}", f"{metrics[f'{v}.z1_peak']:.2f}",
            f"{metrics[f'{v}.zeta_final']:+.5f}", f"{metrics[f'{v}.u_c_hat']:+.4f}", f"{metrics[f'{v}.v_c_hat']:+.4f}",
        )
    console.print(table)
    converge = metrics["time_to_converge"]
    console.print(
        f"|theta| final {metrics['theta_final']:.4f} (peak {metrics['theta_peak']:.2f});  "
        + ("never converged" if math.isnan(converge) else f"converged (|z1| < {Z1_TOLERANCE} m, |zeta| < {ZETA_TOLERANCE} m/s, |theta| < {THETA_TOLERANCE}) from t = {converge:.1f} s")
    )


def summarize_command(args: argparse.Namespace) -> int:
    log = load_run(args.log)
    print_summary(log, run_metrics(log))
    if not log.complete:
        console.print("[yellow]log has no footer (killed run): recovered by linear scan[/]")
    return 0


def plot_command(args: argparse.Namespace) -> int:
    from cosim.plots import plot_errors, plot_trajectories

    log = load_run(args.log)
    folder = args.out or args.log.parent
    stem = args.log.stem
    for figure in (
        plot_trajectories(log, folder / f"{stem}-trajectories.png"),
        plot_errors(log, folder / f"{stem}-errors.png"),
    ):
        console.print(f"figure: {figure}")
    return 0
