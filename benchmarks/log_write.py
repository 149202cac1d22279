"""Run-log write throughput: steps per second for a three-vessel fleet, 6000 steps.

Goal: 6000 steps x 3 vessels in about two seconds (>= 3000 steps/s) with a flush every step.
Baseline, timed in the same run: the same vessel records JSON-encoded and written by the plain
mcap Writer in its default 1 MiB chunks, without the Foxglove channels or per-step flushes.
The ratio says what the Foxglove scene, the network channels and crash safety cost.

The log is written by `write_packed_step` (records as flat floats), the orchestrator's per-tick
path.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.writer import Writer

from cosim.log.reader import load_run
from cosim.log.writer import RunLogWriter

STEPS = 6000
VESSELS = ("v1", "v2", "v3")
EDGES = (("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2"))
FIELDS = {"x": 1, "y": 1, "psi": 1, "u_r": 1, "v_r": 1, "r": 1, "tau": 3, "z1": 3,
          "gamma": 1, "xi": 1, "zeta": 1, "nu_c_hat": 2, "phi_hat": 4}
FLEET_FIELDS = {"theta": 2, "V_c": 1}
DT = 0.1


def make_steps() -> list[tuple[float, dict, dict, list]]:
    rng = np.random.default_rng(7)
    steps = []
    for tick in range(STEPS):
        vessels = {
            vessel_id: {name: float(rng.normal()) if length == 1 else rng.normal(size=length) for name, length in FIELDS.items()}
            for vessel_id in VESSELS
        }
        fleet = {"theta": rng.normal(size=2), "V_c": float(rng.normal())}
        edges = [(source, destination, max(tick - 1, 0), float(rng.normal())) for source, destination in EDGES]
        steps.append((tick * DT, vessels, fleet, edges))
    return steps


def writer_arguments() -> dict:
    circle = np.column_stack((np.cos(np.linspace(0, 2 * np.pi, 181)), np.sin(np.linspace(0, 2 * np.pi, 181))))
    return {
        "run_id": "bench", "scenario_name": "bench", "scenario_yaml": "name: bench\n", "seed": 0,
        "vessel_ids": VESSELS, "edges": EDGES, "vessel_fields": FIELDS, "fleet_fields": FLEET_FIELDS,
        "paths": dict.fromkeys(VESSELS, 30.0 * circle),
    }


def pack(fields: dict[str, int], records: list[dict]) -> list[float]:
    flat: list[float] = []
    for record in records:
        for name, length in fields.items():
            value = record[name]
            flat += [value] if length == 1 else value.tolist()
    return flat


def packed_steps(steps: list) -> list[tuple[float, list, list, list, int]]:
    """The steps as the orchestrator hands them over: flat floats, edges in the log's order."""
    packed = []
    for tick, (t, vessels, fleet, edges) in enumerate(steps):
        values = {(source, destination): value for source, destination, _, value in edges}
        packed.append((
            t, pack(FIELDS, [vessels[vessel_id] for vessel_id in VESSELS]), pack(FLEET_FIELDS, [fleet]),
            [values[edge] for edge in EDGES], max(tick - 1, 0),
        ))
    return packed


def time_packed_run_log(path: Path, steps: list) -> float:
    path.unlink(missing_ok=True)
    start = time.perf_counter()
    with RunLogWriter(path, **writer_arguments()) as log:
        for tick, (t, vessels, fleet, edges, tick_sent) in enumerate(steps):
            log.write_packed_step(tick, t, vessels, fleet, edges, tick_sent)
    return time.perf_counter() - start


def time_baseline(path: Path, steps: list) -> float:
    start = time.perf_counter()
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("record", "jsonschema", b'{"type":"object"}')
        channels = {vessel_id: writer.register_channel(f"/{vessel_id}", "json", schema) for vessel_id in VESSELS}
        for tick, (t, vessels, _, _) in enumerate(steps):
            log_time = round(t * 1e9)
            for vessel_id, record in vessels.items():
                message = {"tick": tick, "t": t}
                message.update({k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in record.items()})
                writer.add_message(channels[vessel_id], log_time, json.dumps(message).encode(), log_time)
        writer.finish()
    return time.perf_counter() - start


def main() -> None:
    steps = make_steps()
    packed = packed_steps(steps)
    with tempfile.TemporaryDirectory() as tmp:
        run_log = Path(tmp) / "run.mcap"
        ours = min(time_packed_run_log(run_log, packed) for _ in range(3))
        baseline = min(time_baseline(Path(tmp) / "baseline.mcap", steps) for _ in range(3))
        start = time.perf_counter()
        loaded = load_run(run_log)
        read_time = time.perf_counter() - start
        size_mb = run_log.stat().st_size / 1e6
    assert len(loaded.ticks) == STEPS
    print(f"run log write_packed_step: {STEPS} steps x {len(VESSELS)} vessels in {ours:.2f} s = "
          f"{STEPS / ours:,.0f} steps/s ({1e6 * ours / STEPS:.0f} us/step, {size_mb:.1f} MB)")
    print(f"baseline (plain mcap, vessel records only, 1 MiB chunks): {baseline:.2f} s = {STEPS / baseline:,.0f} steps/s")
    print(f"ratio run log / baseline time: {ours / baseline:.2f}")
    print(f"goal: >= 3000 steps/s -> {'met' if STEPS / ours >= 3000 else 'NOT met'}")
    print(f"load_run of the same file: {read_time:.2f} s")


if __name__ == "__main__":
    main()
