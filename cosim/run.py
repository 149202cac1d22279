"""Run one scenario end to end: assemble, drive the lockstep clock, log, plot, summarise."""

from __future__ import annotations

import math
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from agents.registry import FleetEvaluator, law_kind
from agents.vessel_agent import VesselAgent, record_fields
from cosim.assembly import build_agent, neighbour_ids, record_layouts
from cosim.config import Scenario
from cosim.log.reader import RunLog, load_run
from cosim.log.writer import RunLogWriter, finish_on_signals
from cosim.step_recorder import StepRecorder
from cosim.summary import run_metrics
from cosim.transport.inprocess import run_inprocess
from cosim.transport.keys import RunKeys

if TYPE_CHECKING:
    from cosim.transport.zenoh_session import ZenohSettings

PATH_DRAWING_POINTS = 400


def new_run_id() -> str:
    """Sortable and unique enough for concurrent runs on one machine: UTC time + random tag."""
    return datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S") + "-" + secrets.token_hex(3)


@dataclass
class RunResult:
    run_id: str
    log_path: Path
    ticks: int
    wall_time: float
    metrics: dict[str, float]
    log: RunLog  # the log as read back, so callers need not read it again
    figures: list[Path] = field(default_factory=list)


def evaluation_truth_phi_u(scenario: Scenario) -> tuple[float, ...] | None:
    """The true uncertain parameters the controller estimates, where its type has them."""
    truth = getattr(scenario.controller, "truth_phi_u", None)
    return None if truth is None else truth.values()


def path_drawings(scenario: Scenario) -> dict[str, np.ndarray]:
    """Each desired path as a polyline: whole when finite, else as far as the run can travel."""
    drawings = {}
    for vessel in scenario.resolved_vessels():
        path = vessel.build_path()
        speed = getattr(vessel.controller, "v_d", 1.0)
        reach = 1.2 * speed * scenario.time.duration + 1.0
        end = min(path.length, reach) if math.isfinite(path.length) else reach
        drawings[vessel.id] = path.polyline(PATH_DRAWING_POINTS, end)
    return drawings


def open_log(scenario: Scenario, run_id: str, log_path: Path, fleet: FleetEvaluator) -> RunLogWriter:
    kind = law_kind(scenario.controller.type)
    ids = [v.id for v in scenario.vessels]
    edges = [(ids[i], ids[j]) for a, b in scenario.edge_indices() for i, j in ((a, b), (b, a))]
    return RunLogWriter(
        log_path,
        run_id=run_id,
        scenario_name=scenario.name,
        scenario_yaml=scenario.to_yaml(),
        seed=scenario.seed,
        vessel_ids=ids,
        edges=edges,
        vessel_fields=record_fields(kind.record_fields, (), kind.message_size),  # what crossed edges is logged per edge
        fleet_fields=fleet.fields,
        paths=path_drawings(scenario),
        edge_payload_length=kind.message_size,
        flush_every=scenario.log.flush_every,
    )


def make_recorder(
    scenario: Scenario,
    writer: RunLogWriter | None,
    on_step: Callable[[int], None] | None,
    fleet: FleetEvaluator,
) -> StepRecorder:
    resolved = scenario.resolved_vessels()
    return StepRecorder(
        vessel_ids=[v.id for v in resolved],
        layouts=record_layouts(scenario),
        in_neighbours={v.id: neighbour_ids(scenario, v) for v in resolved},
        fleet=fleet,
        writer=writer,
        time_of=lambda tick: tick * scenario.time.step,
        on_step=on_step,
    )


def build_agents(scenario: Scenario) -> list[VesselAgent]:
    """Every vessel's agent, plants loaded and checked; all closed again if one fails."""
    agents: list[VesselAgent] = []
    try:
        for index in range(len(scenario.vessels)):
            agents.append(build_agent(scenario, index))
    except BaseException:
        close_agents(agents)
        raise
    return agents


def close_agents(agents: list[VesselAgent]) -> None:
    for agent in agents:
        agent.close()


def drive_inprocess(scenario: Scenario, run_id: str, agents: list[VesselAgent], recorder: StepRecorder) -> None:
    keys = RunKeys(scenario.transport.zenoh.prefix, run_id)
    run_inprocess(agents, keys, scenario.steps + 1, recorder)


def run_scenario(
    scenario: Scenario,
    *,
    run_id: str | None = None,
    log_path: Path | None = None,
    on_step: Callable[[int], None] | None = None,
    figures: bool | None = None,
    zenoh: "ZenohSettings | None" = None,
) -> RunResult:
    """Run `scenario`; ticks 0..steps, the last one only recorded.

    In process by default; over Zenoh with agents spawned here when the scenario says so; with
    `zenoh` settings, as the orchestrator of agents started elsewhere (`cosim agent`).
    """
    run_id = run_id or new_run_id()
    log_path = Path(log_path) if log_path is not None else scenario.log_path(run_id)
    started = time.perf_counter()
    # In-process plants are loaded before the log exists: a bad FMU leaves no empty log behind.
    in_process = zenoh is None and scenario.transport.kind == "inprocess"
    agents = build_agents(scenario) if in_process else []
    try:
        fleet = law_kind(scenario.controller.type).fleet(scenario)
        with open_log(scenario, run_id, log_path, fleet) as writer, finish_on_signals(writer):
            recorder = make_recorder(scenario, writer, on_step, fleet)
            if zenoh is not None:
                from cosim.distributed import drive_zenoh

                drive_zenoh(scenario, run_id, recorder, zenoh)
            elif in_process:
                drive_inprocess(scenario, run_id, agents, recorder)
            else:
                from cosim.distributed import drive_local_zenoh

                drive_local_zenoh(scenario, run_id, recorder)
    finally:
        close_agents(agents)
    wall_time = time.perf_counter() - started
    log = load_run(log_path)
    result = RunResult(
        run_id, log_path, recorder.ticks_done, wall_time,
        run_metrics(log, (scenario.current.u_c, scenario.current.v_c), evaluation_truth_phi_u(scenario)),
        log,
    )
    if scenario.log.figures if figures is None else figures:
        from cosim.plots import plot_errors, plot_trajectories

        stem = log_path.with_suffix("")
        result.figures = [
            plot_trajectories(log, stem.parent / f"{stem.name}-trajectories.png"),
            plot_errors(log, stem.parent / f"{stem.name}-errors.png"),
        ]
    return result
