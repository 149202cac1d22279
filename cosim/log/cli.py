"""`cosim log summary RUN.mcap` and `cosim log plot RUN.mcap`: look at a run log without Foxglove."""

from __future__ import annotations

import argparse
from pathlib import Path

from cosim.log.reader import RunLog, load_run


def summarise(log: RunLog) -> str:
    """A few lines saying what run this is, how far it got and whether it ended cleanly."""
    run = log.run
    lines = [
        f"run {run.get('run_id', '?')}: scenario {run.get('scenario_name', '?')}, seed {run.get('seed', '?')}, "
        f"written by {run.get('created_by', '?')}",
        "file complete" if log.complete else "file has no footer (killed run): whole steps recovered by linear scan",
    ]
    if len(log.ticks):
        lines.append(f"{len(log.ticks)} steps, ticks {log.ticks[0]}..{log.ticks[-1]}, t = {log.t[0]:g}..{log.t[-1]:g} s")
    else:
        lines.append("no steps")
    fields = ", ".join(next(iter(log.vessels.values()), {}))
    lines.append(f"vessels {', '.join(log.vessel_ids)}; fields {fields}")
    lines.append(f"fleet fields {', '.join(log.fleet) or 'none'}")
    for (source, destination), messages in log.edges.items():
        lines.append(f"edge {source} -> {destination}: {len(messages['tick'])} messages")
    lines.extend(f"fault: {fault}" for fault in log.faults)
    return "\n".join(lines)


def _summary(args: argparse.Namespace) -> int:
    print(summarise(load_run(args.log)))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from cosim.plots import plot_errors, plot_trajectories  # matplotlib only when plotting

    log = load_run(args.log)
    out = args.out if args.out is not None else args.log.parent
    stem = args.log.stem
    print(plot_trajectories(log, out / f"{stem}_trajectories.png"))
    print(plot_errors(log, out / f"{stem}_errors.png"))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("log", help="summarise or plot a run log (MCAP)")
    verbs = parser.add_subparsers(dest="log_verb", required=True, metavar="ACTION")

    summary = verbs.add_parser("summary", help="what run a log holds and how far it got")
    summary.add_argument("log", type=Path, help="run log (.mcap)")
    summary.set_defaults(handler=_summary)

    plot = verbs.add_parser("plot", help="draw the trajectory and error figures (PNG)")
    plot.add_argument("log", type=Path, help="run log (.mcap)")
    plot.add_argument("--out", type=Path, default=None, help="directory for the figures (default: beside the log)")
    plot.set_defaults(handler=_plot)
