"""The hundred-vessel fleet (configs/fleet100.yaml) in process and over Zenoh: time, memory, and
whether it converged.

Over Zenoh every vessel is its own `cosim agent` process, a hundred on this machine, started as
`cosim run --transport zenoh` starts them (TLS with throw-away keys, the orchestrator a router
with the run's access control). A sampler thread reads /proc every `--sample` s: the resident
set (VmRSS) and the proportional set (Pss: each shared page split among the processes sharing
it) of this process and every process descended from it, each summed over the processes; the
peaks are printed. Summed RSS counts the pages every agent shares (the interpreter, numpy,
Zenoh's library) once per process; summed PSS is what the run takes from the machine.

Convergence, from the log: every vessel within |z1| < 0.5 m and |zeta| < 0.01 m/s (the project's
per-vessel tolerances) and every link of the graph within |xi_i - xi_j| < 0.05 (the project's
tolerance on |theta|, which for the paper's two links is about the same, applied to each of the
99 links), from that time to the end; the project's own fleet-wide |theta| < 0.05 is printed
beside it.

    python benchmarks/fleet100.py [--duration 600] [--transport both|inprocess|zenoh] [--count 100]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cosim.config.loading import load_scenario
from cosim.controllers.cpf import THETA_TOLERANCE, Z1_TOLERANCE, ZETA_TOLERANCE
from cosim.controllers.measures import time_to_converge
from cosim.locations import CONFIGS
from cosim.log.reader import RunLog, load_run
from cosim.run import run_scenario

from process_cpu import TickMeter

PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024


def descendants(root: int) -> list[int]:
    """`root` and every live process descended from it."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                text = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parent[int(entry)] = int(text[text.rindex(")") + 2 :].split()[1])
    family, frontier = [root], [root]
    while frontier:
        pid = frontier.pop()
        children = [child for child, of in parent.items() if of == pid]
        family += children
        frontier += children
    return family


def memory_kb(pid: int) -> tuple[int, int] | None:
    """(RSS, PSS) of one process in kB, None if it is gone."""
    try:
        rss = int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE_KB
        rollup = Path(f"/proc/{pid}/smaps_rollup").read_text()
    except (OSError, IndexError, ValueError):
        return None
    pss = next((int(line.split()[1]) for line in rollup.splitlines() if line.startswith("Pss:")), 0)
    return rss, pss


class MemorySampler(threading.Thread):
    """Summed RSS and PSS of this process's family every `every` seconds, and the peaks."""

    def __init__(self, every: float) -> None:
        super().__init__(daemon=True)
        self.every = every
        self.samples: list[tuple[float, int, int, int, int]] = []  # (time, rss, pss, processes, largest child rss)
        self._done = threading.Event()

    def run(self) -> None:
        me = os.getpid()
        while not self._done.is_set():
            samples = {pid: memory_kb(pid) for pid in descendants(me)}
            samples = {pid: sample for pid, sample in samples.items() if sample is not None}
            child = max((rss for pid, (rss, _) in samples.items() if pid != me), default=0)
            self.samples.append((
                time.perf_counter(), sum(rss for rss, _ in samples.values()), sum(pss for _, pss in samples.values()),
                len(samples), child,
            ))
            self._done.wait(self.every)

    def stop(self) -> None:
        self._done.set()
        self.join()

    def peaks(self, start: float = -math.inf, end: float = math.inf) -> tuple[int, int, int, int]:
        """(RSS kB, PSS kB, processes, largest child RSS kB), each the peak over [start, end]."""
        window = [sample[1:] for sample in self.samples if start <= sample[0] <= end] or [(0, 0, 0, 0)]
        return tuple(max(column) for column in zip(*window))


def convergence(log: RunLog, links: list[tuple[int, int]]) -> dict[str, float]:
    """Final errors and the times from which the criteria above hold to the end."""
    ids = log.vessel_ids
    z1 = np.array([np.linalg.norm(log.vessels[v]["z1"], axis=1) for v in ids])
    zeta = np.array([np.abs(log.vessels[v]["zeta"]) for v in ids])
    xi = np.array([np.ravel(log.vessels[v]["xi"]) for v in ids])
    link = np.max([np.abs(xi[i] - xi[j]) for i, j in links], axis=0)
    theta = np.linalg.norm(log.fleet["theta"], axis=1)
    vessels = (z1.max(axis=0) < Z1_TOLERANCE) & (zeta.max(axis=0) < ZETA_TOLERANCE)
    return {
        "theta": theta[-1], "z1": z1[:, -1].max(), "zeta": zeta[:, -1].max(), "link": link[-1],
        "converged": time_to_converge(log.t, vessels & (link < THETA_TOLERANCE)),
        "converged_theta": time_to_converge(log.t, vessels & (theta < THETA_TOLERANCE)),
    }


def run_once(transport: str, count: int, duration: float, folder: Path, every: float) -> None:
    scenario = load_scenario(
        CONFIGS / "fleet100.yaml",
        [f"fleet.count={count}", f"time.duration={duration}", f"transport.kind={transport}", "log.figures=false"],
    )
    meter = TickMeter(last_tick=scenario.steps)
    sampler = MemorySampler(every)
    sampler.start()
    started = time.perf_counter()
    try:
        result = run_scenario(scenario, log_path=folder / f"{transport}.mcap", on_step=meter)
    finally:
        sampler.stop()
    wall = time.perf_counter() - started
    first_tick = meter.first[0] - started if meter.first else float("nan")
    c = convergence(load_run(result.log_path), scenario.edge_indices())  # xi of every link: the log has it
    print(
        f"{transport:9s} {count} vessels, {duration:g} s ({scenario.steps} steps): wall {wall:6.1f} s "
        f"(up to tick 0: {first_tick:5.1f} s; then {meter.rate():6.1f} ticks/s, "
        f"CPU per tick {1e3 * meter.cpu_per_tick():6.1f} ms all processes)"
    )
    def megabytes(peaks: tuple[int, ...]) -> str:
        rss, pss, processes, child = peaks
        return (f"{processes} processes, summed RSS {rss / 1024:6.0f} MiB, summed PSS {pss / 1024:6.0f} MiB, "
                f"largest child RSS {child / 1024:4.0f} MiB")

    ticking = (meter.first[0], meter.last[0]) if meter.first and meter.last else (math.inf, -math.inf)
    print(f"{'':9s} peak memory while ticking: {megabytes(sampler.peaks(*ticking))}")
    print(f"{'':9s} peak memory over the run:  {megabytes(sampler.peaks())} (start-up, metrics included)")
    def since(t: float) -> str:
        return "never" if np.isnan(t) else f"t = {t:.1f} s"

    print(
        f"{'':9s} end: |theta| {c['theta']:.4f}, max |z1| {c['z1']:.3f} m, max |zeta| {c['zeta']:.4f} m/s, "
        f"max link |xi_i - xi_j| {c['link']:.4f}; converged (every link < {THETA_TOLERANCE}) from "
        f"{since(c['converged'])}; fleet-wide |theta| < {THETA_TOLERANCE} from {since(c['converged_theta'])}"
    )

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds (default: the scenario's 600)")
    parser.add_argument("--count", type=int, default=100, help="vessels (default 100)")
    parser.add_argument("--transport", choices=("both", "inprocess", "zenoh"), default="both")
    parser.add_argument("--sample", type=float, default=2.0, help="seconds between memory samples")
    args = parser.parse_args()
    transports = ("inprocess", "zenoh") if args.transport == "both" else (args.transport,)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{os.cpu_count()} cores, load average {load} before the runs")
    with tempfile.TemporaryDirectory(prefix="cosim-fleet100-") as folder:
        for transport in transports:
            run_once(transport, args.count, args.duration, Path(folder), args.sample)


if __name__ == "__main__":
    main()
