"""`cosim check FILE [--set KEY=VALUE ...]`: validate a scenario without running it."""

from __future__ import annotations

import argparse

from cosim.config.loading import load_scenario
from cosim.config.scenario import Scenario


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check",
        help="validate a scenario file without running it",
        description="Validate a scenario (its extends chain and overrides included) and print "
        "a short summary, or the first problem found.",
    )
    parser.add_argument("file", help="scenario YAML file")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one key, e.g. controller.gains.K2=150 or vessels.0.R=2 (repeatable)",
    )
    parser.add_argument(
        "--resolved",
        action="store_true",
        help="print the fully resolved scenario as YAML instead of the summary",
    )
    parser.set_defaults(handler=_check)


def summary(scenario: Scenario) -> str:
    ids = [vessel.id for vessel in scenario.vessels]
    edges = ", ".join(f"{ids[i]}-{ids[j]}" for i, j in scenario.edge_indices()) or "none"
    graph = scenario.graph.topology or "edges"
    transport = scenario.transport
    where = f", prefix {transport.zenoh.prefix!r}" if transport.kind == "zenoh" else ""
    paths = [vessel.path.describe() for vessel in scenario.vessels]
    if len(set(paths)) == 1:
        path_text = f"all {paths[0]}"
    else:
        path_text = "; ".join(f"{vessel_id}: {path}" for vessel_id, path in zip(ids, paths))
    lines = [
        f"scenario {scenario.name!r} is valid",
        f"  vessels    {len(ids)}: {', '.join(ids)}",
        f"  paths      {path_text}",
        f"  graph      {graph}: {edges}",
        f"  time       {scenario.steps} steps of {scenario.time.step:g} s = {scenario.time.duration:g} s",
        f"  controller {scenario.controller.type}",
        f"  transport  {transport.kind} (deadline {transport.deadline:g} s{where})",
    ]
    return "\n".join(lines)


def _check(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.file, args.overrides)
    print(scenario.to_yaml() if args.resolved else f"{args.file}: {summary(scenario)}")
    return 0
