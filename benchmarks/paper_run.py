"""`cosim run configs/paper.yaml` as a whole process, figures included, beside the plain numpy
script of the same closed loop (`paper_numpy.py`), both timed in the same run.

Each round runs, one after the other: `cosim run` as a user does (the total), `cosim run`
again with its phases marked (start-up to the first tick, the tick loop and the log writing
inside it, metrics from the loop's end, figures), and the numpy script (its own phases). The
medians of `--rounds` rounds are printed, with the ratio of the totals (goal: at most 0.35) and
how far the script's trajectories are from the run's (they are the same discrete closed loop
computed apart, so they should agree to rounding).

    python benchmarks/paper_run.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "configs" / "paper.yaml"
NUMPY_SCRIPT = Path(__file__).resolve().parent / "paper_numpy.py"

# Run in the child: `cosim run` with perf_counter marks (CLOCK_MONOTONIC, the same clock in
# every process here) around the loop, the log writes, the metrics and the figures.
MARKED = """
import time
import dataclasses, json, sys
import cosim.run
from cosim.cli import main
from cosim.controllers import registry
from cosim.log.writer import RunLogWriter

marks, writing = {}, [0.0]

def marked(name, function):
    def call(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            marks[name] = (start, time.perf_counter())
    return call

def timed_write(self, *args, _write=RunLogWriter.write_packed_step, **kwargs):
    start = time.perf_counter()
    try:
        return _write(self, *args, **kwargs)
    finally:
        writing[0] += time.perf_counter() - start

cosim.run.drive = marked("loop", cosim.run.drive)
RunLogWriter.write_packed_step = timed_write
kind = registry.CONTROLLER_TYPES["cpf"]
try:  # figures drawn in a worker process: timed as the run waits for them
    from cosim.figure_worker import FigureWorkers
    FigureWorkers.draw = marked("figures", FigureWorkers.draw)
    figures = kind.figures
except ImportError:  # figures drawn in the run's process
    figures = marked("figures", kind.figures)
registry.CONTROLLER_TYPES["cpf"] = dataclasses.replace(kind, metrics=marked("metrics", kind.metrics), figures=figures)
code = main(sys.argv[1:])
print(json.dumps({"marks": marks, "writing": writing[0], "done": time.perf_counter()}))
sys.exit(code)
"""


def environment() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def cosim_run(log: Path) -> float:
    """Wall time of `python -m cosim run configs/paper.yaml`, spawn to exit."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cosim", "run", str(SCENARIO), "--log", str(log)],
                   cwd=ROOT, env=environment(), check=True, capture_output=True)
    return time.perf_counter() - started


def cosim_phases(log: Path) -> dict[str, float]:
    """The phases of one marked `cosim run`, s."""
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", MARKED, "run", str(SCENARIO), "--log", str(log)],
                          cwd=ROOT, env=environment(), check=True, capture_output=True, text=True)
    ended = time.perf_counter()
    report = json.loads(done.stdout.strip().splitlines()[-1])
    marks = report["marks"]
    (loop_start, loop_end), (_, metrics_end) = marks["loop"], marks["metrics"]
    figures_start, figures_end = marks["figures"]
    return {
        "start-up": loop_start - started, "loop": loop_end - loop_start, "of which log writing": report["writing"],
        "metrics": metrics_end - loop_end, "figures": figures_end - figures_start,
        "summary and exit": ended - figures_end, "total": ended - started,
    }


def numpy_run(out: Path) -> tuple[float, dict[str, float]]:
    started = time.perf_counter()
    done = subprocess.run([sys.executable, str(NUMPY_SCRIPT), "--out", str(out)],
                          check=True, capture_output=True, text=True)
    total = time.perf_counter() - started
    report = json.loads(done.stdout.strip().splitlines()[-1])
    phases = {name: report[name] for name in ("loop", "metrics", "figures")}
    return total, {"start-up": total - sum(phases.values()), **phases, "total": total}


def deviation(log: Path, trajectories: Path) -> float:
    """Largest |x|, |y| (m) or |psi| (rad) difference between the run's log and the script."""
    sys.path.insert(0, str(ROOT))
    from cosim.log.reader import load_run  # lazy: the repository's path is set up above

    run = load_run(log)
    script = np.load(trajectories)
    pose = np.stack([np.stack([run.vessels[v][name] for name in ("x", "y", "psi")], axis=1) for v in run.vessel_ids], axis=1)
    return float(np.max(np.abs(pose - script)))


def median(rows: list[dict[str, float]]) -> dict[str, float]:
    return {name: statistics.median(row[name] for row in rows) for name in rows[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    totals, phases, scripts = [], [], []
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        for round_ in range(args.rounds):
            totals.append(cosim_run(work / f"plain-{round_}.mcap"))
            phases.append(cosim_phases(work / f"marked-{round_}.mcap"))
            scripts.append(numpy_run(work / f"numpy-{round_}"))
            print(f"round {round_ + 1}: cosim run {totals[-1]:.2f} s, numpy script {scripts[-1][0]:.2f} s", flush=True)
        worst = deviation(work / "plain-0.mcap", work / "numpy-0" / "numpy-trajectories.npy")
    total, script_total = statistics.median(totals), statistics.median(s[0] for s in scripts)
    print(f"\nmedians of {args.rounds} (s)      cosim run (marked)   numpy script")
    cosim_phase, script_phase = median(phases), median([s[1] for s in scripts])
    for name in cosim_phase:
        print(f"  {name:20s} {cosim_phase[name]:10.3f} {script_phase.get(name, float('nan')):14.3f}")
    print(f"cosim run, whole process: {total:.2f} s; numpy script: {script_total:.2f} s; "
          f"ratio {total / script_total:.3f} (goal <= 0.35)")
    print(f"largest pose difference between the two closed loops: {worst:.2e} (m or rad)")


if __name__ == "__main__":
    main()
