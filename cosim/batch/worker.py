"""One case, as a worker process runs it: plain data in, plain data out.

A task names the scenario by file and overrides, so nothing unpicklable (FMU handles,
sessions, validated models) crosses a process or machine boundary, and every worker
builds the scenario exactly as `cosim run FILE --set ...` would, in the working directory
the task names (a pool's worker serves many cases, perhaps of batches started from
different directories).
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path

from cosim.config.loading import load_scenario
from cosim.errors import CosimError
from cosim.run import run_scenario

OK = "ok"
FAILED = "failed"


@dataclass(frozen=True)
class CaseTask:
    case_id: str
    scenario_file: str  # absolute
    overrides: tuple[str, ...]
    log_path: str  # absolute; the case's MCAP log
    workdir: str | None = None  # absolute; where the case runs (None: wherever the worker is)


@dataclass(frozen=True)
class CaseOutcome:
    case_id: str
    status: str  # OK or FAILED
    error: str  # "" when ok; a CosimError's message, or "<ExceptionType>: <message>"
    vessels: int | None  # fleet size, once the scenario loaded
    wall_time: float  # s, loading and running the case
    metrics: dict[str, float] = field(default_factory=dict)
    traceback: str = ""  # for an unexpected exception (a bug, not a user error)
    worker: str = ""  # "host:pid" of the process that ran the case


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def prepare_worker() -> None:
    """What a pool worker does once, as it starts, before its first case: the imports every
    case needs are this module's own, so they are made by then, once per process."""


def failed(case_id: str, error: str, wall_time: float = math.nan) -> CaseOutcome:
    return CaseOutcome(case_id, FAILED, error, None, wall_time)


def run_case(task: CaseTask) -> CaseOutcome:
    """Load and run one case; any exception becomes a failed outcome, never a raise."""
    return replace(_run_case(task), worker=worker_name())


def _run_case(task: CaseTask) -> CaseOutcome:
    started = time.perf_counter()
    vessels = None
    try:
        if task.workdir is not None:
            try:
                os.chdir(task.workdir)
            except OSError as error:
                return failed(task.case_id, f"cannot run in {task.workdir}: {error.strerror}", time.perf_counter() - started)
        scenario = load_scenario(task.scenario_file, task.overrides)
        vessels = len(scenario.vessels)
        log_path = Path(task.log_path)
        log_path.parent.mkdir(parents=True, exist_ok=True)
        log_path.unlink(missing_ok=True)  # a case runs again only after it failed: its old log goes
        result = run_scenario(scenario, run_id=task.case_id, log_path=log_path, figures=False)
    except CosimError as error:
        return CaseOutcome(task.case_id, FAILED, str(error), vessels, time.perf_counter() - started)
    except Exception as error:  # noqa: BLE001 - a batch records every failure and goes on
        return CaseOutcome(
            task.case_id, FAILED, f"{type(error).__name__}: {error}", vessels,
            time.perf_counter() - started, traceback=traceback.format_exc(),
        )
    return CaseOutcome(task.case_id, OK, "", vessels, time.perf_counter() - started, dict(result.metrics))
