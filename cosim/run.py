"""Run one scenario end to end: plan it, bring its agents up, drive the lockstep clock, log,
measure and draw.

Every transport goes through the same door: the agents are up with their plants loaded
before the log is opened, so a bad FMU fails the run with no log behind, and one tick loop
(`cosim.transport.lockstep.drive`) clocks them all.
"""

from __future__ import annotations

import math
import secrets
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from cosim.assembly import build_agents, close_agents, fmu_file
from cosim.config.scenario import Scenario
from cosim.local_agents import spawned_orchestrator
from cosim.log.reader import RunLog, load_run
from cosim.log.writer import RunLogWriter, finish_on_signals
from cosim.plan import RunPlan, make_plan
from cosim.step_recorder import StepRecorder
from cosim.transport.inprocess import InProcessTransport
from cosim.transport.lockstep import Transport, drive
from cosim.transport.zenoh_orchestrator import ZenohOrchestrator
from cosim.transport.zenoh_session import ZenohSettings

PATH_DRAWING_POINTS = 400


def new_run_id() -> str:
    """Sortable and unique enough for concurrent runs on one machine: UTC time + random tag."""
    return datetime.now(UTC).strftime("%Y%m%dT%H%M%S") + "-" + secrets.token_hex(3)


@dataclass
class RunResult:
    run_id: str
    log_path: Path
    ticks: int
    wall_time: float
    metrics: dict[str, float]
    log: RunLog  # the log as read back, so callers need not read it again
    figures: list[Path] = field(default_factory=list)


def path_drawings(plan: RunPlan) -> dict[str, np.ndarray]:
    """Each desired path as a polyline: whole when finite, else as far as the run can travel."""
    drawings = {}
    for vessel in plan.vessels:
        reach = 1.2 * plan.controller.path_speed(vessel.controller) * plan.scenario.time.duration + 1.0
        end = min(vessel.path.length, reach) if math.isfinite(vessel.path.length) else reach
        drawings[vessel.id] = vessel.path.polyline(PATH_DRAWING_POINTS, end)
    return drawings


def open_log(plan: RunPlan, run_id: str, log_path: Path, sessions: dict[str, str] | None = None) -> RunLogWriter:
    """The run's log; `sessions` (vessel -> Zenoh session id) gives each edge's source session."""
    scenario = plan.scenario
    return RunLogWriter(
        log_path,
        run_id=run_id,
        scenario_name=scenario.name,
        scenario_yaml=scenario.to_yaml(),
        seed=scenario.seed,
        vessel_ids=plan.ids,
        edges=plan.edges,
        vessel_fields=plan.logged_fields,
        fleet_fields=plan.fleet.fields,
        paths=path_drawings(plan),
        edge_payload_length=plan.message_size,
        flush_every=scenario.log.flush_every,
        edge_sources={(a, b): sessions[a] for a, b in plan.edges if a in sessions} if sessions else None,
        edge_fields=None if plan.links is None or not plan.edges else {"dropped": 1, "age": 1},
    )


@contextmanager
def open_transport(plan: RunPlan, run_id: str, zenoh: ZenohSettings | None, *, secure: bool = True) -> Iterator[Transport]:
    """The run's agents behind one `Transport`: hosted here (in process), spawned here as
    processes over Zenoh (over TLS with throw-away keys unless not `secure`), or started
    elsewhere (`zenoh` settings given: this is their orchestrator)."""
    scenario = plan.scenario
    timeouts = {"deadline": scenario.transport.deadline, "start_timeout": scenario.transport.start_timeout}
    if zenoh is not None:
        with ZenohOrchestrator(plan.ids, zenoh.run_keys(run_id), zenoh, edges=plan.edges, **timeouts) as orchestrator:
            yield orchestrator
    elif scenario.transport.kind == "inprocess":
        agents = build_agents(plan)
        try:
            yield InProcessTransport(agents, plan.links)
        finally:
            close_agents(agents)
    else:
        for vessel in plan.vessels:
            fmu_file(vessel.fmu)  # build the project's FMUs once, before the agents race for them
        with spawned_orchestrator(plan, run_id, secure=secure, **timeouts) as orchestrator:
            yield orchestrator


def run_scenario(
    scenario: Scenario,
    *,
    run_id: str | None = None,
    log_path: Path | None = None,
    on_step: Callable[[int], None] | None = None,
    figures: bool | None = None,
    zenoh: ZenohSettings | None = None,
    secure: bool = True,
) -> RunResult:
    """Run `scenario`; ticks 0..steps, the last one only recorded.

    In process by default; over Zenoh with agents spawned here when the scenario says so (over
    TLS with throw-away keys unless not `secure`); with `zenoh` settings, as the orchestrator of
    agents started elsewhere (`cosim agent`).
    """
    run_id = run_id or new_run_id()
    log_path = Path(log_path) if log_path is not None else scenario.log_path(run_id)
    started = time.perf_counter()
    plan = make_plan(scenario)
    with open_transport(plan, run_id, zenoh, secure=secure) as transport:
        transport.start()
        with open_log(plan, run_id, log_path, transport.sessions()) as writer, finish_on_signals(writer):
            recorder = StepRecorder(plan, writer, on_step)
            drive(transport, plan.ticks, recorder)
    wall_time = time.perf_counter() - started
    log = load_run(log_path)
    settings = [v.controller for v in plan.vessels]
    result = RunResult(run_id, log_path, recorder.ticks_done, wall_time, plan.controller.metrics(log, settings), log)
    if scenario.log.figures if figures is None else figures:
        result.figures = plan.controller.figures(log, log_path.with_suffix(""))
    return result
