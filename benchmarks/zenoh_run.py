"""Ticks per second of real fleets over Zenoh, beside the bare barrier of the same shape.

Cases: the paper's scenario (3 agent processes on the line graph) and an 8-vessel fleet on a
ring (configs/ring8.yaml), each a full co-simulation (FMU plants, CPF law, MCAP log) with one
`cosim agent` process per vessel, timed from the first to the last logged tick; beside each,
the bare barrier (clock -> states -> records, no physics, no log) with the same number of agent
processes and the same graph, timed in the same run. Goal: at least 80 % of the barrier's rate.

    python benchmarks/zenoh_run.py [--ticks 2000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from zenoh_barrier import bare_barrier_rate  # noqa: E402

from cosim.config import load_scenario  # noqa: E402
from cosim.locations import CONFIGS  # noqa: E402
from cosim.run import run_scenario  # noqa: E402


def fleet_rate(config: Path, ticks: int, folder: Path) -> tuple[float, list[tuple[int, int]]]:
    """(ticks/s of the co-simulation over Zenoh, its directed edges as vessel indices)."""
    probe = load_scenario(config)
    scenario = load_scenario(
        config, [f"time.duration={ticks * probe.time.step}", "transport.kind=zenoh", "log.figures=false"]
    )
    stamps: list[float] = []
    run_scenario(scenario, log_path=folder / f"{scenario.name}.mcap", on_step=lambda tick: stamps.append(time.perf_counter()))
    edges = [pair for a, b in scenario.edge_indices() for pair in ((a, b), (b, a))]
    return (len(stamps) - 1) / (stamps[-1] - stamps[0]), edges


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        for config in (CONFIGS / "paper.yaml", CONFIGS / "ring8.yaml"):
            rate, edges = fleet_rate(config, args.ticks, Path(folder))
            n = len(load_scenario(config).vessels)
            barrier = bare_barrier_rate(n, edges, args.ticks, zenoh_mode="peer")
            print(
                f"{config.name:12s} {n} agent processes: co-simulation {rate:6.0f} ticks/s, "
                f"bare barrier {barrier:6.0f} ticks/s, ratio {rate / barrier:5.1%} (goal >= 80 %)"
            )


if __name__ == "__main__":
    main()
