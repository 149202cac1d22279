"""Ticks per second of real fleets over Zenoh, beside the bare barrier of the same shape.

Cases: the paper's scenario (3 agent processes on the line graph) and an 8-vessel fleet on a
ring (configs/ring8.yaml), each a full co-simulation (FMU plants, CPF law, MCAP log) with one
`cosim agent` process per vessel, timed from the first to the last logged tick; beside each,
the bare barrier (clock -> states -> records, no physics, no log) with the same number of agent
processes and the same graph, timed in the same run. Goal: at least 80 % of the barrier's rate.
Beside the rates: the CPU time a tick costs all processes together, and how many cores they
kept busy (near the machine's core count, CPU time and not message latency sets the rate). That
CPU is set against the barrier's plus 1.2 times what the same ticks cost in one process (the
in-process run timed in the same run): goal, the co-simulation's CPU per tick within it. Each
CPU figure is split between the orchestrator's process and the agents' processes together.

The co-simulation runs secure (`cosim run --transport zenoh`'s default: throw-away keys, the
orchestrator a TLS router with the run's access control, the agents its clients) and plain
(`--insecure`: peers on loopback, no TLS), each timed in the same run; `--tls on|off` runs one.

On a shared 2-core machine one run of each swings by 20 % and more, and the CPU goal compares a
difference of two such figures: `--rounds` runs every case that many times, interleaved (so a
slow spell of the machine touches all of them), and reports the median of each figure.

    python benchmarks/zenoh_run.py [--ticks 2000] [--tls both|on|off] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from zenoh_barrier import bare_barrier

from cosim.config.loading import load_scenario
from cosim.locations import CONFIGS
from cosim.run import run_scenario

from process_cpu import TickMeter


def co_simulation(config: Path, ticks: int, folder: Path, secure: bool) -> tuple[TickMeter, list[tuple[int, int]]]:
    """(rate and CPU per tick of the co-simulation over Zenoh, its directed edges as vessel indices)."""
    probe = load_scenario(config)
    scenario = load_scenario(
        config, [f"time.duration={(ticks - 1) * probe.time.step}", "transport.kind=zenoh", "log.figures=false"]
    )
    meter = TickMeter(last_tick=scenario.steps)
    log = folder / f"{scenario.name}-{'tls' if secure else 'plain'}.mcap"
    run_scenario(scenario, log_path=log, on_step=meter, secure=secure)
    edges = [pair for a, b in scenario.edge_indices() for pair in ((a, b), (b, a))]
    return meter, edges


def in_process(config: Path, ticks: int, folder: Path) -> TickMeter:
    """The same co-simulation in one process: the CPU a tick costs without Zenoh."""
    probe = load_scenario(config)
    scenario = load_scenario(
        config, [f"time.duration={(ticks - 1) * probe.time.step}", "transport.kind=inprocess", "log.figures=false"]
    )
    meter = TickMeter(last_tick=scenario.steps)
    run_scenario(scenario, log_path=folder / f"{scenario.name}-inprocess.mcap", on_step=meter)
    return meter


class Median:
    """The median rate, CPU per tick and cores busy of several runs of one case."""

    def __init__(self, meters: list[TickMeter]) -> None:
        self.rates = sorted(meter.rate() for meter in meters)
        self.cpu = statistics.median(meter.cpu_per_tick() for meter in meters)
        self.orchestrator_cpu = statistics.median(meter.own_cpu_per_tick() for meter in meters)
        self.agents_cpu = statistics.median(meter.children_cpu_per_tick() for meter in meters)
        self.rate = statistics.median(self.rates)
        self.cores_busy = statistics.median(meter.cores_busy() for meter in meters)

    def split(self) -> str:
        """Where the CPU goes: the orchestrator's process and the agents' together (medians)."""
        return f"orchestrator {1e6 * self.orchestrator_cpu:.0f}, agents {1e6 * self.agents_cpu:.0f}"

    def spread(self) -> str:
        return "" if len(self.rates) < 2 else f" (runs {self.rates[0]:.0f}-{self.rates[-1]:.0f})"


def paired_excess(runs: list[TickMeter], barriers: list[TickMeter], alone: list[TickMeter]) -> list[float]:
    """Per round, the co-simulation's CPU a tick over the barrier's of the same round, in units
    of that round's in-process CPU: a slow spell of the machine shifts a round's three alike."""
    return [(run.cpu_per_tick() - barrier.cpu_per_tick()) / one.cpu_per_tick()
            for run, barrier, one in zip(runs, barriers, alone)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--tls", choices=("both", "on", "off"), default="both",
                        help="the co-simulation over TLS with access control, plain, or both (default)")
    parser.add_argument("--rounds", type=int, default=3, help="runs of every case, interleaved; medians reported")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds {args.rounds}: expected at least 1")
    variants = {"both": (True, False), "on": (True,), "off": (False,)}[args.tls]
    print(f"medians of {args.rounds} interleaved rounds, {args.ticks} ticks each")
    with tempfile.TemporaryDirectory() as folder:
        for config in (CONFIGS / "paper.yaml", CONFIGS / "ring8.yaml"):
            n = len(load_scenario(config).vessels)
            meters: dict[str, list[TickMeter]] = {}
            for round_ in range(args.rounds):
                logs = Path(folder) / f"{config.stem}-{round_}"
                logs.mkdir()
                for secure in variants:
                    run, edges = co_simulation(config, args.ticks, logs, secure)
                    meters.setdefault(f"secure={secure}", []).append(run)
                meters.setdefault("barrier", []).append(bare_barrier(n, edges, args.ticks, zenoh_mode="peer"))
                meters.setdefault("alone", []).append(in_process(config, args.ticks, logs))
            barrier, alone = Median(meters["barrier"]), Median(meters["alone"])
            runs = {secure: Median(meters[f"secure={secure}"]) for secure in variants}
            budget = barrier.cpu + 1.2 * alone.cpu
            print(f"{config.name:12s} {n} agent processes; bare barrier (plain peers) {barrier.rate:6.0f} ticks/s{barrier.spread()}, "
                  f"CPU per tick {1e6 * barrier.cpu:5.0f} us ({barrier.split()}), cores busy {barrier.cores_busy:.2f} "
                  f"of {os.cpu_count()}")
            for secure, run in runs.items():
                label = "TLS + ACL (router, clients)" if secure else "plain (peer mesh)"
                print(
                    f"{'':12s} co-simulation {label:28s} {run.rate:6.0f} ticks/s{run.spread()}, ratio to barrier "
                    f"{run.rate / barrier.rate:5.1%} (goal >= 80 %); CPU per tick {1e6 * run.cpu:5.0f} us ({run.split()}); "
                    f"cores busy {run.cores_busy:.2f}"
                )
                over = paired_excess(meters[f"secure={secure}"], meters["barrier"], meters["alone"])
                print(
                    f"{'':12s}   CPU per tick {1e6 * run.cpu:5.0f} us against the barrier's plus 1.2x in process "
                    f"({1e6 * barrier.cpu:.0f} + 1.2 x {1e6 * alone.cpu:.0f} = {1e6 * budget:.0f} us): "
                    f"{'met' if run.cpu <= budget else 'not met'}; over the barrier, round by round, "
                    f"{', '.join(f'{x:.1f}' for x in over)}x the in-process CPU: median {statistics.median(over):.1f}x "
                    f"(goal <= 1.2x)"
                )
            if len(runs) == 2:
                print(f"{'':12s} TLS costs {runs[True].cpu / runs[False].cpu - 1:+.1%} CPU per tick, "
                      f"{runs[True].rate / runs[False].rate - 1:+.1%} rate")


if __name__ == "__main__":
    main()
