"""Verbs for runs across machines: `cosim agent` (one vessel here) and `cosim orchestrate`.

With the run's keys (`--keys DIR` or the scenario's `transport.zenoh.tls`) every session is
mutual TLS against the run's CA: the orchestrator is the run's router, applying its access
control, and each agent its client. Without keys, listening beyond loopback needs `--insecure`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.config.loading import load_scenario
from cosim.config.scenario import Scenario
from cosim.controllers.registry import controller_type
from cosim.errors import ConfigError
from cosim.run_cli import add_scenario_arguments, add_view_arguments, console, live_address, print_summary

if TYPE_CHECKING:
    from cosim.security.certificates import KeyFolder, TlsIdentity


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-id", required=True, help="run id shared by the orchestrator and all its agents")
    parser.add_argument("--mode", choices=("peer", "client", "router"), help="zenoh session mode (default: the scenario's; with keys: router for the orchestrator, client for an agent)")
    parser.add_argument("--listen", action="append", metavar="ENDPOINT", help="endpoint to listen on, e.g. tls/0.0.0.0:7447 (repeatable)")
    parser.add_argument("--connect", action="append", metavar="ENDPOINT", help="endpoint to connect to, e.g. tls/10.0.0.1:7447 (repeatable)")
    add_security_arguments(parser)


def add_security_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--keys", type=Path, metavar="DIR", help="the run's key folder (cosim keys init): mutual TLS and per-edge access control (default: the scenario's transport.zenoh.tls)")
    parser.add_argument("--insecure", action="store_true", help="allow plain TCP on endpoints other machines can reach: anyone who reaches them can join the run")


def register(subparsers: argparse._SubParsersAction) -> None:
    agent = subparsers.add_parser("agent", help="run one vessel's agent (and its plant) on this machine")
    add_scenario_arguments(agent)
    agent.add_argument("--vessel", required=True, help="vessel id in the scenario")
    add_zenoh_arguments(agent)
    agent.set_defaults(handler=agent_verb)

    orchestrate = subparsers.add_parser("orchestrate", help="run the lockstep clock and the log of a distributed run")
    add_scenario_arguments(orchestrate)
    add_zenoh_arguments(orchestrate)
    orchestrate.add_argument("--log", type=Path, help="MCAP file to write (default: the scenario's log.path)")
    orchestrate.add_argument("--no-figures", action="store_true", help="skip the trajectory and error figures")
    add_view_arguments(orchestrate)
    orchestrate.set_defaults(handler=orchestrate_verb)


def key_folder(args: argparse.Namespace, scenario: Scenario) -> KeyFolder | None:
    """The run's keys: `--keys`, else the scenario's `transport.zenoh.tls`, else none."""
    # lazy: cryptography is a twentieth of a second of start-up the other verbs skip
    from cosim.security.certificates import KeyFolder

    folder = args.keys if args.keys is not None else scenario.transport.zenoh.tls
    if folder is None:
        return None
    if args.insecure:
        raise ConfigError("--insecure and the run's keys exclude each other: with keys every link is TLS")
    return KeyFolder(folder)


def identity(keys: KeyFolder | None, name: str) -> TlsIdentity | None:
    return None if keys is None else keys.identity(name)


def agent_verb(args: argparse.Namespace) -> int:
    # lazy: the plan, the plant layer and zenoh are a second of start-up the other verbs skip
    from cosim.assembly import build_agent
    from cosim.local_agents import check_server_names, zenoh_settings
    from cosim.plan import make_plan
    from cosim.transport.zenoh_agent import run_agent

    scenario = load_scenario(args.scenario, args.overrides)
    ids = [v.id for v in scenario.vessels]
    if args.vessel not in ids:
        raise ConfigError(f"{args.scenario}: vessels: no vessel {args.vessel!r} (vessels: {', '.join(ids)})")
    keys = key_folder(args, scenario)
    settings = zenoh_settings(
        scenario, mode=args.mode, listen=args.listen, connect=args.connect,
        tls=identity(keys, args.vessel), insecure=args.insecure,
    )
    if keys is not None:
        check_server_names(keys, settings.connect, "connect")
    plan = make_plan(scenario)
    agent = build_agent(plan, args.vessel)
    try:
        ticks = run_agent(
            agent, settings.run_keys(args.run_id), settings, links=plan.links,
            start_timeout=scenario.transport.start_timeout,
            tick_timeout=max(30.0, 3 * scenario.transport.deadline),
            ticks=scenario.steps + 1,
        )
    finally:
        agent.close()
    console.print(f"agent {args.vessel}: {ticks} ticks")
    return 0


def orchestrate_verb(args: argparse.Namespace) -> int:
    # lazy: the run's imports (zenoh, mcap, the plant layer) are a second of start-up
    from cosim.local_agents import check_server_names, zenoh_settings
    from cosim.run import run_scenario
    from cosim.security.certificates import ORCHESTRATOR

    scenario = load_scenario(args.scenario, args.overrides)
    keys = key_folder(args, scenario)
    settings = zenoh_settings(
        scenario, mode=args.mode, listen=args.listen, connect=args.connect,
        tls=identity(keys, ORCHESTRATOR), insecure=args.insecure,
    )
    if keys is not None:
        if not settings.listen:
            raise ConfigError("the orchestrator of a run with keys is its router: give --listen tls/HOST:PORT")
        check_server_names(keys, settings.listen, "listen")
    security = "mutual TLS, per-edge access control" if keys is not None else "plain, no TLS"
    console.print(f"run {args.run_id}: waiting for agents {', '.join(v.id for v in scenario.vessels)} ({security})")
    result = run_scenario(
        scenario, run_id=args.run_id, log_path=args.log,
        figures=False if args.no_figures else None, zenoh=settings,
        live=live_address(args), realtime=args.realtime,
    )
    print_summary(controller_type(scenario.controller.type), result.log, result.metrics)
    console.print(f"log: {result.log_path}  ({result.ticks} ticks in {result.wall_time:.1f} s)")
    return 0
