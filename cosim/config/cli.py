"""`cosim check FILE [--set KEY=VALUE ...] [--no-fmu]`: validate a scenario without running it.

Besides the schema, every FMU the scenario names is opened once as a run opens it (the
project's own built first), so a broken FMU is named before a run or a batch starts; all
vessels are tried and each broken one is one line. `--no-fmu` checks the schema alone.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence

from cosim.config.loading import load_scenario
from cosim.config.scenario import Scenario


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check",
        help="validate a scenario file and open its FMUs without running it",
        description="Validate a scenario (its extends chain and overrides included), open every "
        "FMU it names once as a run would (building the project's own first), and print a short "
        "summary, or the schema's first problem, or one line per vessel whose FMU cannot run.",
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
    parser.add_argument(
        "--no-fmu",
        action="store_true",
        help="check the scenario's schema only: do not build, load or instantiate its FMUs",
    )
    parser.set_defaults(handler=_check)


def summary(scenario: Scenario, fmus: Sequence[str] = ()) -> str:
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
    lines += [f"  {'fmus' if i == 0 else '':<11}{line}" for i, line in enumerate(fmus)]
    return "\n".join(lines)


def _opened(opened: Mapping[str, list[str]]) -> list[str]:
    return [f"{', '.join(ids)}: {label} loaded and initialised" for label, ids in opened.items()]


def _check(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.file, args.overrides)
    if args.no_fmu:
        fmus = ["not opened (--no-fmu)"]
    else:
        # lazy: the plan, the plant layer and fmpy are start-up every other verb skips
        from cosim.fmu_check import check_plants
        from cosim.plan import make_plan

        check = check_plants(scenario)
        notes = sys.stderr if args.resolved else sys.stdout  # --resolved prints nothing but YAML
        for line in check.built:
            print(line, file=notes)
        if check.problems:
            for line in check.problems:
                print(f"cosim: error: {line}", file=sys.stderr)
            return 2
        make_plan(scenario)  # what the plan reads of the opened FMUs (a controller's truth) holds too
        fmus = _opened(check.opened)
    print(scenario.to_yaml() if args.resolved else f"{args.file}: {summary(scenario, fmus)}")
    return 0
