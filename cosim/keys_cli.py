"""`cosim keys`: the run CA and certificates of secure distributed runs, and the access control
a run's router will apply.

    cosim keys init DIR SCENARIO [--host 10.0.0.1 ...] [--days 30]
    cosim keys add DIR NAME [--host ...] [--replace]
    cosim keys export DIR NAME OUT        the files one machine needs: ca.crt, NAME.crt, NAME.key
    cosim keys acl SCENARIO [--run-id ID]  print the generated access control (JSON)

Private keys are written owner-only (0600) and never printed.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from cosim.config.loading import load_scenario
from cosim.errors import CosimError
from cosim.run_cli import add_scenario_arguments, console
from cosim.transport.keys import RunKeys

DEFAULT_DAYS = 30  # cosim.security.certificates.DEFAULT_DAYS, stated here to keep cryptography off start-up


def register(subparsers: argparse._SubParsersAction) -> None:
    keys = subparsers.add_parser("keys", help="make the run CA and certificates of secure runs; show their access control")
    verbs = keys.add_subparsers(dest="keys_verb", required=True, metavar="ACTION")

    init = verbs.add_parser("init", help="a new run CA and one certificate per participant (orchestrator and each vessel)")
    init.add_argument("folder", type=Path, metavar="DIR", help="new key folder (made owner-only)")
    add_scenario_arguments(init)
    add_host_arguments(init)
    init.set_defaults(handler=init_command)

    add = verbs.add_parser("add", help="one more certificate from the folder's CA (a new vessel, or a renewal)")
    add.add_argument("folder", type=Path, metavar="DIR", help="key folder made by `cosim keys init`")
    add.add_argument("name", help="vessel id, or `orchestrator`")
    add_host_arguments(add)
    add.add_argument("--replace", action="store_true", help="replace an existing certificate and key of that name")
    add.set_defaults(handler=add_command)

    export = verbs.add_parser("export", help="copy what one participant's machine needs (never the CA's key)")
    export.add_argument("folder", type=Path, metavar="DIR", help="key folder made by `cosim keys init`")
    export.add_argument("name", help="vessel id, or `orchestrator`")
    export.add_argument("out", type=Path, metavar="OUT", help="new folder for that machine")
    export.set_defaults(handler=export_command)

    acl = verbs.add_parser("acl", help="print the access control the orchestrator's router applies to a run")
    add_scenario_arguments(acl)
    acl.add_argument("--run-id", default="RUN_ID", help="run id of the keys (default: RUN_ID)")
    acl.set_defaults(handler=acl_command)


def add_host_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--host", action="append", default=[], metavar="HOST",
        help="address or DNS name the agents dial to reach the orchestrator (its certificate names it; "
        "localhost, 127.0.0.1 and ::1 always; repeatable)",
    )
    parser.add_argument("--days", type=float, default=DEFAULT_DAYS, help=f"validity in days (default {DEFAULT_DAYS})")


def _show(written: list[Path]) -> None:
    for path in written:
        console.print(f"wrote {path}{'  (owner-only)' if path.suffix == '.key' else ''}", soft_wrap=True)


def init_command(args: argparse.Namespace) -> int:
    # lazy: cryptography is a twentieth of a second of start-up the other verbs skip
    from cosim.security.certificates import KeyFolder

    scenario = load_scenario(args.scenario, args.overrides)
    ids = [v.id for v in scenario.vessels]
    written = KeyFolder(args.folder).init(f"cosim run {scenario.name}", ids, hosts=args.host, days=args.days)
    _show(written)
    console.print(
        f"copy to each machine only what it needs: `cosim keys export {args.folder} NAME OUT`; "
        f"keep {args.folder / 'ca.key'} with whoever issues certificates",
        soft_wrap=True,
    )
    return 0


def add_command(args: argparse.Namespace) -> int:
    from cosim.security.certificates import KeyFolder  # lazy: cryptography is start-up the other verbs skip

    _show(KeyFolder(args.folder).add(args.name, hosts=args.host, days=args.days, replace=args.replace))
    return 0


def export_command(args: argparse.Namespace) -> int:
    from cosim.security.certificates import CA_CERTIFICATE, ORCHESTRATOR, KeyFolder  # lazy: cryptography is start-up

    folder = KeyFolder(args.folder)
    folder.identity(args.name)  # exports only what is good to use
    if args.out.exists():
        raise CosimError(f"{args.out}: already there; export into a new folder")
    args.out.mkdir(parents=True)
    args.out.chmod(0o700)
    files = [folder.ca_path, folder.certificate_path(args.name), folder.key_path(args.name)]
    if args.name != ORCHESTRATOR and folder.certificate_path(ORCHESTRATOR).exists():
        files.append(folder.certificate_path(ORCHESTRATOR))  # so an agent can check the address it dials
    written = []
    for source in files:
        target = args.out / (CA_CERTIFICATE if source == folder.ca_path else source.name)
        shutil.copyfile(source, target)
        target.chmod(0o600 if target.suffix == ".key" else 0o644)
        written.append(target)
    _show(written)
    return 0


def acl_command(args: argparse.Namespace) -> int:
    # lazy: the plan reads FMUs, a second of start-up the other verbs skip
    from cosim.plan import make_plan
    from cosim.security.access_control import access_control

    scenario = load_scenario(args.scenario, args.overrides)
    plan = make_plan(scenario)
    keys_of_run = _run_keys(scenario.transport.zenoh.prefix, args.run_id)
    print(json.dumps(access_control(keys_of_run, plan.ids, plan.edges), indent=2))
    return 0


def _run_keys(prefix: str, run_id: str) -> RunKeys:
    try:
        return RunKeys(prefix, run_id)
    except ValueError as error:
        raise CosimError(str(error)) from None
