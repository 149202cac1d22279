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
from typing import TYPE_CHECKING

import numpy as np

from cosim.assembly import build_agents, close_agents, fmu_file
from cosim.config.scenario import Scenario
from cosim.controllers.registry import controller_type
from cosim.log.live import LiveView
from cosim.log.reader import RunLog
from cosim.log.writer import RunLogWriter, finish_on_signals
from cosim.pacing import paced
from cosim.plan import RunPlan, make_plan
from cosim.step_recorder import LINK_EDGE_FIELDS, StepRecorder
from cosim.transport.inprocess import InProcessTransport
from cosim.transport.lockstep import Transport, drive

if TYPE_CHECKING:
    from cosim.figure_worker import FigureWorkers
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
    log: RunLog  # what the run kept for its metrics and figures (`cosim.history`), not read back
    figures: list[Path] = field(default_factory=list)


def path_drawings(plan: RunPlan) -> dict[str, np.ndarray]:
    """Each desired path as a polyline: whole when finite, else as far as the run can travel."""
    drawings = {}
    for vessel in plan.vessels:
        reach = 1.2 * plan.controller.path_speed(vessel.controller) * plan.scenario.time.duration + 1.0
        end = min(vessel.path.length, reach) if math.isfinite(vessel.path.length) else reach
        drawings[vessel.id] = vessel.path.polyline(PATH_DRAWING_POINTS, end)
    return drawings


def open_log(
    plan: RunPlan, run_id: str, log_path: Path, sessions: dict[str, str] | None = None,
    live: tuple[str, int] | None = None,
) -> RunLogWriter:
    """The run's log; `sessions` (vessel -> Zenoh session id) gives each edge's source session;
    `live` (host, port) serves it on a Foxglove WebSocket server as well, while it is written."""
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
        compression=scenario.log.compression,
        edge_sources={(a, b): sessions[a] for a, b in plan.edges if a in sessions} if sessions else None,
        edge_fields=None if plan.links is None or not plan.edges else LINK_EDGE_FIELDS,
        norm_fields=[name for name, length in plan.logged_fields.items() if length > 1],
        live=None if live is None else LiveView(*live),
    )


@contextmanager
def open_transport(plan: RunPlan, run_id: str, zenoh: ZenohSettings | None, *, secure: bool = True) -> Iterator[Transport]:
    """The run's agents behind one `Transport`: hosted here (in process), spawned here as
    processes over Zenoh (over TLS with throw-away keys unless not `secure`), or started
    elsewhere (`zenoh` settings given: this is their orchestrator)."""
    scenario = plan.scenario
    timeouts = {"deadline": scenario.transport.deadline, "start_timeout": scenario.transport.start_timeout}
    if zenoh is not None:
        # lazy: Zenoh and the run's TLS keys are start-up an in-process run never needs
        from cosim.transport.zenoh_orchestrator import ZenohOrchestrator

        with ZenohOrchestrator(plan.ids, zenoh.run_keys(run_id), zenoh, edges=plan.edges, **timeouts) as orchestrator:
            yield orchestrator
    elif scenario.transport.kind == "inprocess":
        agents = build_agents(plan)
        try:
            yield InProcessTransport(agents, plan.links)
        finally:
            close_agents(agents)
    else:
        # lazy: Zenoh and the run's TLS keys are start-up an in-process run never needs
        from cosim.local_agents import spawned_orchestrator

        for vessel in plan.vessels:
            fmu_file(vessel.fmu)  # build the project's FMUs once, before the agents race for them
        with spawned_orchestrator(plan, run_id, secure=secure, **timeouts) as orchestrator:
            yield orchestrator


@contextmanager
def figure_workers(scenario: Scenario, draw: bool) -> Iterator[FigureWorkers | None]:
    """The processes that draw the run's figures, started now so that their start-up overlaps
    the run (`cosim.figure_worker`); None when the run draws none."""
    if not draw:
        yield None
        return
    # lazy: the workers' process machinery is start-up a run without figures never needs
    from cosim.figure_worker import FigureWorkers

    with FigureWorkers(len(controller_type(scenario.controller.type).figures)) as workers:
        yield workers


def run_scenario(
    scenario: Scenario,
    *,
    run_id: str | None = None,
    log_path: Path | None = None,
    on_step: Callable[[int], None] | None = None,
    figures: bool | None = None,
    zenoh: ZenohSettings | None = None,
    secure: bool = True,
    live: tuple[str, int] | None = None,
    realtime: float | None = None,
) -> RunResult:
    """Run `scenario`; ticks 0..steps, the last one only recorded.

    In process by default; over Zenoh with agents spawned here when the scenario says so (over
    TLS with throw-away keys unless not `secure`); with `zenoh` settings, as the orchestrator of
    agents started elsewhere (`cosim agent`). `live` (host, port): served to Foxglove while it
    runs; `realtime`: the clock paced to that many simulated seconds per wall second.
    """
    run_id = run_id or new_run_id()
    log_path = Path(log_path) if log_path is not None else scenario.log_path(run_id)
    with figure_workers(scenario, scenario.log.figures if figures is None else figures) as drawers:
        started = time.perf_counter()
        plan = make_plan(scenario)
        with open_transport(plan, run_id, zenoh, secure=secure) as transport:
            transport.start()
            with open_log(plan, run_id, log_path, transport.sessions(), live) as writer, finish_on_signals(writer):
                recorder = StepRecorder(plan, writer, on_step)
                drive(transport, plan.ticks, paced(recorder, writer, plan.time_of, realtime))
        wall_time = time.perf_counter() - started
        log = recorder.history.run_log(
            log_path, {"run_id": run_id, "scenario_name": scenario.name, "seed": str(scenario.seed)},
            scenario.to_yaml(), path_drawings(plan),
        )
        settings = [v.controller for v in plan.vessels]
        result = RunResult(run_id, log_path, recorder.ticks_done, wall_time, plan.controller.metrics(log, settings), log)
        if drawers is not None:
            result.figures = drawers.draw(plan.controller.figures, log, log_path.with_suffix(""))
    return result
