"""The `cosim` command: one entry point, one verb per job.

Each verb group lives in its own module exposing `register(subparsers)`; this module only
assembles them and turns user errors into one-line messages with a non-zero exit status.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from cosim.errors import CosimError

VERB_MODULES = [
    "cosim.run_cli",
    "cosim.distributed_cli",
    "cosim.keys_cli",
    "cosim.config.cli",
    "cosim.batch.cli",
    "cosim.fmu.cli",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulation of marine vessel fleets under cooperative control: FMU plants, "
        "agents over Zenoh, one lockstep clock, MCAP logs.",
    )
    subparsers = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for module_name in VERB_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def entry() -> None:
    """The `cosim` command: `main`, then the process ends with its code."""
    end_process(main())


def teardown_is_unsafe() -> bool:
    """Whether this process left an FMU instance unfreed (`cosim.plant.fmi_access.unfreed_instances`)."""
    plant_access = sys.modules.get("cosim.plant.fmi_access")  # loaded only by verbs that open FMUs
    return plant_access is not None and bool(plant_access.unfreed_instances())


def end_process(code: int) -> None:
    """Exit with `code`; without the interpreter's teardown when it is unsafe: every file of
    the run is closed by then, only the standard streams are left to flush."""
    if teardown_is_unsafe():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except CosimError as error:
        print(f"cosim: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`cosim fmu inspect x.fmu | head`): nothing left to say to it.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    entry()
