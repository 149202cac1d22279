"""In-process cost of one vessel for one tick (a vessel-step), at 8, 32 and 96 vessels.

Generated fleets of configs/fleet100.yaml (`fleet.count` set; star graph, paper plant and law),
`--duration` s each, timed over the tick loop alone (`drive`: agents, transport, recorder; no
start-up): with the run's MCAP log, and with a writer that discards every step (the log's own
cost apart, as the log has its own benchmark: log_write.py). A third run with the laws and
plants wrapped in timers splits the logless figure into the law (`control` and `advance` of
every control law), the plant (`step` of every plant) and the rest: the agent cycle, inboxes,
record packing, the fleet evaluation, the recorder and its history. Best of `--repeat` each,
the three runs taking turns.
Goal: at most 20 us per vessel-step, flat in fleet size.

    python benchmarks/vessel_step.py [--sizes 8 32 96] [--duration 60] [--repeat 3] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosim.assembly import build_agents, close_agents
from cosim.config.loading import load_scenario
from cosim.errors import CosimError
from cosim.locations import CONFIGS
from cosim.plan import RunPlan, make_plan
from cosim.run import open_log
from cosim.step_recorder import StepRecorder
from cosim.transport.inprocess import InProcessTransport
from cosim.transport.lockstep import drive

MODES = ("log", "discard", "split")


class DiscardingWriter:
    """Takes every step and keeps nothing: the loop without the log."""

    def write_packed_step(self, *step: Any) -> None:
        pass


def timed(function: Callable[..., Any], total: list[float]) -> Callable[..., Any]:
    def call(*args: Any) -> Any:
        start = time.perf_counter()
        result = function(*args)
        total[0] += time.perf_counter() - start
        return result

    return call


class Timed:
    """An agent's law or plant with some of its methods timed into `total`, the rest passed on
    (compiled classes take no new attributes, so the wrapping is around the object)."""

    def __init__(self, inner: Any, methods: tuple[str, ...], total: list[float]) -> None:
        self._inner = inner
        for name in methods:
            setattr(self, name, timed(getattr(inner, name), total))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


def loop(plan: RunPlan, folder: Path, mode: str) -> tuple[float, float, float]:
    """(loop wall time, time in the laws, time in the plants) of one run; `mode` is "log",
    "discard" or "split" (discard, laws and plants timed)."""
    agents = build_agents(plan)
    law_time, plant_time = [0.0], [0.0]
    if mode == "split":
        for agent in agents:
            agent.law = Timed(agent.law, ("control", "advance"), law_time)
            agent.plant = Timed(agent.plant, ("step",), plant_time)
    try:
        transport = InProcessTransport(agents, plan.links)
        if mode == "log":
            with open_log(plan, "vessel-step", folder / f"{len(agents)}-{time.monotonic_ns()}.mcap") as writer:
                started = time.perf_counter()
                drive(transport, plan.ticks, StepRecorder(plan, writer))
                wall = time.perf_counter() - started
        else:
            started = time.perf_counter()
            drive(transport, plan.ticks, StepRecorder(plan, DiscardingWriter()))  # type: ignore[arg-type]
            wall = time.perf_counter() - started
    finally:
        close_agents(agents)
    return wall, law_time[0], plant_time[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[8, 32, 96])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario override for every size (e.g. log.flush_every=20), as `cosim run --set`")
    args = parser.parse_args()
    try:  # a bad --set is named before anything runs
        plans = {
            size: make_plan(load_scenario(
                CONFIGS / "fleet100.yaml",
                [f"fleet.count={size}", f"time.duration={args.duration}", "time.control_step=0.1", "log.figures=false", *args.set],
            ))
            for size in args.sizes
        }
    except CosimError as error:
        parser.error(str(error))
    print(f"us per vessel-step (best of {args.repeat}), {args.duration:g} s runs; goal <= 20, flat in fleet size")
    print(f"{'vessels':>7} {'with log':>9} {'no log':>7} {'law':>6} {'plant':>6} {'rest':>6}  shares of the logless figure")
    with tempfile.TemporaryDirectory() as folder:
        for size, plan in plans.items():
            steps = plan.ticks * size
            runs: dict[str, list[tuple[float, float, float]]] = {mode: [] for mode in MODES}
            for _ in range(args.repeat):  # the modes in turn, so that a slow spell of the machine hits them alike
                for mode in MODES:
                    runs[mode].append(loop(plan, Path(folder), mode))
            per = {mode: min(results, key=lambda r: r[0]) for mode, results in runs.items()}
            logged, bare = (1e6 * per[mode][0] / steps for mode in ("log", "discard"))
            law, plant = (1e6 * value / steps for value in per["split"][1:])
            rest = bare - law - plant
            print(f"{size:7d} {logged:9.1f} {bare:7.1f} {law:6.1f} {plant:6.1f} {rest:6.1f}  "
                  f"law {law / bare:.0%}, plant {plant / bare:.0%}, rest {rest / bare:.0%}", flush=True)


if __name__ == "__main__":
    main()
