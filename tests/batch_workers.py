"""Case functions for pool tests, importable by spawned workers (sent by name)."""

from __future__ import annotations

import os

from cosim.batch.worker import CaseOutcome, CaseTask, run_case

DIE = "die"


def run_or_die(task: CaseTask) -> CaseOutcome:
    """A case, except that the one named DIE takes its worker process down with it."""
    if task.case_id == DIE:
        os._exit(7)
    return run_case(task)
