"""Verbs that run a scenario and read its log: `run`, `summarize`, `plot`."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import yaml
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from cosim.config.loading import load_scenario
from cosim.controllers.registry import ControllerType, controller_type
from cosim.errors import CosimError
from cosim.log.reader import RunLog, load_run

console = Console(stderr=True)

LIVE_HOST = "127.0.0.1"  # loopback unless told: the live view has no access control
LIVE_PORT = 8765  # Foxglove's default for a WebSocket connection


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
    run.add_argument("--keys", type=Path, metavar="DIR", help="--transport zenoh: the run's key folder (default: throw-away keys made for the run)")
    run.add_argument("--insecure", action="store_true", help="--transport zenoh: plain peers on loopback, no TLS")
    add_view_arguments(run)
    run.set_defaults(handler=run_command)

    summarize = subparsers.add_parser("summarize", help="print the summary table of a run log")
    summarize.add_argument("log", type=Path, help="MCAP run log")
    summarize.set_defaults(handler=summarize_command)

    plot = subparsers.add_parser("plot", help="draw the trajectory and error figures of a run log")
    plot.add_argument("log", type=Path, help="MCAP run log")
    plot.add_argument("--out", type=Path, help="folder for the PNGs (default: beside the log)")
    plot.set_defaults(handler=plot_command)


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """--live and --realtime, for every verb that runs the clock (run, orchestrate)."""
    parser.add_argument(
        "--live", nargs="?", const=f"{LIVE_HOST}:{LIVE_PORT}", metavar="HOST:PORT",
        help=f"serve the run to Foxglove while it goes (a WebSocket server, default {LIVE_HOST}:{LIVE_PORT})",
    )
    parser.add_argument(
        "--realtime", type=_factor, metavar="FACTOR",
        help="pace the clock to wall time: 1 = real time, 10 = ten times faster (default: as fast as it runs)",
    )


def live_address(args: argparse.Namespace) -> tuple[str, int] | None:
    """The --live address, announced on the console, or None without --live."""
    if args.live is None:
        return None
    live = parse_address(args.live)
    console.print(f"live: ws://{live[0]}:{live[1]} (Foxglove: Open connection, Foxglove WebSocket)", soft_wrap=True)
    return live


def parse_address(text: str) -> tuple[str, int]:
    """`HOST:PORT`, `HOST` or `:PORT` of --live; the missing part from 127.0.0.1:8765."""
    host, _, port = text.rpartition(":") if ":" in text else (text, "", "")
    try:
        number = int(port) if port else LIVE_PORT
    except ValueError:
        raise CosimError(f"--live {text}: expected HOST:PORT, e.g. {LIVE_HOST}:{LIVE_PORT}") from None
    if not 0 <= number <= 65535:
        raise CosimError(f"--live {text}: port {number} is not in 0..65535")
    return host or LIVE_HOST, number


def _factor(text: str) -> float:
    try:
        factor = float(text)
    except ValueError:
        factor = math.nan
    if not (factor > 0.0 and math.isfinite(factor)):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return factor


def run_command(args: argparse.Namespace) -> int:
    from cosim.run import run_scenario  # lazy: keeps every verb's start-up free of the run's imports

    overrides = list(args.overrides)
    if args.transport:
        overrides.append(f"transport.kind={args.transport}")
    if args.keys is not None:
        if args.insecure:
            raise CosimError("--insecure and --keys exclude each other: with keys every link is TLS")
        overrides.append(f"transport.zenoh.tls={args.keys}")
    scenario = load_scenario(args.scenario, overrides)
    live = live_address(args)
    with Progress(
        TextColumn(f"[bold]{scenario.name}[/]"), BarColumn(), MofNCompleteColumn(),
        TextColumn("ticks"), TimeElapsedColumn(), TimeRemainingColumn(), console=console,
    ) as progress:
        total = scenario.steps + 1
        task = progress.add_task("run", total=total)
        # a bar of at most 200 updates: rich's update costs ~10 us, a tick of the paper's run ~150
        stride = max(1, total // 200)

        def on_step(tick: int) -> None:
            if (tick + 1) % stride == 0:
                progress.update(task, completed=tick + 1)

        result = run_scenario(
            scenario, run_id=args.run_id, log_path=args.log, on_step=on_step,
            figures=False if args.no_figures else None, secure=not args.insecure, live=live, realtime=args.realtime,
        )
        progress.update(task, completed=result.ticks)
    print_summary(controller_type(scenario.controller.type), result.log, result.metrics)
    console.print(f"log: {result.log_path}  ({result.ticks} ticks in {result.wall_time:.1f} s)", soft_wrap=True)
    for figure in result.figures:
        console.print(f"figure: {figure}", soft_wrap=True)
    return 0


def print_summary(kind: ControllerType, log: RunLog, metrics: dict[str, float]) -> None:
    summary = kind.summary(log, metrics)
    table = Table(title=f"{log.run.get('scenario_name', '')} at t = {log.t[-1]:.1f} s")
    for column in summary.columns:
        table.add_column(column, justify="right")
    for row in summary.rows:
        table.add_row(*row)
    console.print(table)
    for note in summary.notes:
        console.print(note)


def controller_of(log: RunLog) -> ControllerType:
    """The controller type that made the log, read from the scenario it carries."""
    try:
        name = (yaml.safe_load(log.scenario_yaml) or {}).get("controller", {}).get("type")
        return controller_type(name)
    except (yaml.YAMLError, AttributeError, KeyError):
        raise CosimError(f"{log.path}: the scenario in the log names no known controller type") from None


def read_log(path: Path) -> RunLog:
    log = load_run(path)
    if len(log.ticks) == 0:
        raise CosimError(f"{path}: run log holds no steps")
    return log


def summarize_command(args: argparse.Namespace) -> int:
    log = read_log(args.log)
    kind = controller_of(log)
    print_summary(kind, log, kind.metrics(log, None))
    if not log.complete:
        console.print("[yellow]log has no footer (killed run): recovered by linear scan[/]")
    return 0


def plot_command(args: argparse.Namespace) -> int:
    log = read_log(args.log)
    folder = args.out or args.log.parent
    for draw in controller_of(log).figures:
        console.print(f"figure: {draw(log, folder / args.log.stem)}", soft_wrap=True)
    return 0
