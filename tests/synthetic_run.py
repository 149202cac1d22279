"""A made-up but deterministic three-vessel run for the log and plot tests.

Every step's numbers depend only on its tick (the generator is seeded with it), so the test
process and a writer subprocess produce the same values independently. The motion looks like
the paper's example (vessels closing in on circles of radii 30, 40, 50 m), and each record also
carries a `probe` vector of awkward float64 values (subnormals, -0.0, extremes) to prove the
log round-trips bits.

Run as a script it writes a log slowly, printing each flushed tick, so a test can kill it:
    python synthetic_run.py OUT.mcap STEPS DELAY_S
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

VESSEL_IDS = ("v1", "v2", "v3")
RADII = {"v1": 30.0, "v2": 40.0, "v3": 50.0}
EDGES = (("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2"))
DT = 0.25
V_L = 0.4
SEED = 42
VESSEL_FIELDS = {
    "x": 1, "y": 1, "psi": 1, "u_r": 1, "v_r": 1, "r": 1, "tau": 3, "z1": 3,
    "gamma": 1, "xi": 1, "zeta": 1, "nu_c_hat": 2, "phi_hat": 4, "probe": 4,
}
FLEET_FIELDS = {"theta": 2, "V_c": 1}
SCENARIO_YAML = "name: synthetic\nvessels: [v1, v2, v3]\ngraph: line\nseed: 42\n"
_AWKWARD = (5e-324, -0.0, 1.7976931348623157e308, 2.2250738585072014e-308, 1 / 3, -1e-300, 0.1, 123456789.98765432)


def circle(radius: float, points: int = 181) -> np.ndarray:
    angle = np.linspace(0.0, 2.0 * np.pi, points)
    return np.column_stack((radius * np.cos(angle), radius * np.sin(angle)))


PATHS = {vessel_id: circle(radius) for vessel_id, radius in RADII.items()}


def step_time(tick: int) -> float:
    return tick * DT


def vessel_record(tick: int, index: int, vessel_id: str) -> dict[str, float | np.ndarray]:
    rng = np.random.default_rng([SEED, tick, index])
    t = step_time(tick)
    radius = RADII[vessel_id]
    decay = np.exp(-t / 20.0)
    gamma = V_L * t * radius / RADII["v1"] - 8.0 * index * decay
    angle = gamma / radius
    start = np.array([50.0 + 10.0 * (index + 1), 10.0 * index])
    on_path = radius * np.array([np.cos(angle), np.sin(angle)])
    position = on_path + (start - on_path) * decay + rng.normal(0.0, 0.05, 2)
    psi = angle + np.pi / 2 + 0.3 * decay * np.sin(t)
    probe = rng.normal(0.0, 1.0, 4)
    probe[tick % 4] = _AWKWARD[(tick + index) % len(_AWKWARD)]
    return {
        "x": float(position[0]),
        "y": float(position[1]),
        "psi": float(psi),
        "u_r": float(V_L + rng.normal(0.0, 0.02)),
        "v_r": float(rng.normal(0.0, 0.01)),
        "r": float(V_L / radius + rng.normal(0.0, 1e-3)),
        "tau": rng.normal(0.0, 50.0, 3),
        "z1": np.append((start - on_path) * decay, 0.3 * decay),
        "gamma": float(gamma),
        "xi": float(gamma * RADII["v1"] / radius),
        "zeta": float(0.2 * decay * np.cos(0.5 * t) * (index + 1)),
        "nu_c_hat": np.array([1.0, -1.0]) + 0.3 * decay * rng.normal(0.0, 1.0, 2),
        "phi_hat": rng.normal(0.0, 100.0, 4),
        "probe": probe,
    }


def step(tick: int) -> tuple[float, dict, dict, list]:
    """(t, vessels, fleet, edge_messages) of one step, as the orchestrator hands them over."""
    vessels = {vessel_id: vessel_record(tick, index, vessel_id) for index, vessel_id in enumerate(VESSEL_IDS)}
    xi = np.array([vessels[vessel_id]["xi"] for vessel_id in VESSEL_IDS])
    fleet = {"theta": np.array([xi[1] - xi[0], xi[2] - xi[1]]), "V_c": float(100.0 * np.exp(-step_time(tick) / 15.0))}
    sent = max(tick - 1, 0)
    edge_messages = [
        (source, destination, sent, float(vessel_record(sent, VESSEL_IDS.index(source), source)["xi"]))
        for source, destination in reversed(EDGES)  # out of order on purpose: the writer sorts
    ]
    return step_time(tick), vessels, fleet, edge_messages


def writer_arguments(path: Path) -> dict:
    return {
        "path": path,
        "run_id": "synthetic-0001",
        "scenario_name": "synthetic",
        "scenario_yaml": SCENARIO_YAML,
        "seed": SEED,
        "vessel_ids": VESSEL_IDS,
        "edges": EDGES,
        "vessel_fields": VESSEL_FIELDS,
        "fleet_fields": FLEET_FIELDS,
        "paths": PATHS,
    }


def _flat(owner: str, fields: dict[str, int], record: dict) -> list[float]:
    """A record's values in `fields` order as plain floats, checking every field is there once."""
    if set(record) != set(fields):
        raise ValueError(f"{owner} record: fields {sorted(record)}, expected {sorted(fields)}")
    flat: list[float] = []
    for name, length in fields.items():
        if length == 1:
            flat.append(float(record[name]))
            continue
        values = np.asarray(record[name], dtype=np.float64)
        if values.shape != (length,):
            raise ValueError(f"{owner}: field {name!r} has shape {values.shape}, expected ({length},)")
        flat += values.tolist()
    return flat


def packed_step(writer, vessels: dict, fleet: dict, edge_messages=()) -> tuple[list, list, list, int | None]:
    """(vessels, fleet, edges, tick_sent) for `writer.write_packed_step` from records as dicts
    and edge messages (source, destination, tick_sent, value) in any order: one per edge of
    the writer, all sent at one tick, as the lockstep orchestrator delivers them."""
    if set(vessels) != set(writer.vessel_ids):
        raise ValueError(f"records for {sorted(vessels)}, expected {list(writer.vessel_ids)}")
    vessel_values = [
        value
        for vessel_id in writer.vessel_ids
        for value in _flat(f"vessel {vessel_id!r}", writer.vessel_fields, vessels[vessel_id])
    ]
    messages = {(source, destination): (sent, value) for source, destination, sent, value in edge_messages}
    if len(messages) != len(edge_messages) or set(messages) != set(writer.edges):
        raise ValueError(f"edge messages on {sorted(messages)}, expected one per edge of {sorted(writer.edges)}")
    sent_at = {sent for sent, _ in messages.values()}
    if len(sent_at) > 1:
        raise ValueError(f"edge messages sent at ticks {sorted(sent_at)}, expected one tick")
    edge_values = [
        value
        for edge in writer.edges
        for value in _flat(f"edge {edge}", {"value": writer.edge_payload_length}, {"value": messages[edge][1]})
    ]
    tick_sent = int(sent_at.pop()) if sent_at else None
    return vessel_values, _flat("fleet", writer.fleet_fields, fleet), edge_values, tick_sent


def write_step(writer, tick: int, t: float, vessels: dict, fleet: dict, edge_messages=()) -> None:
    """One step given as dicts (as `step` makes them), written through the writer's only
    path, `write_packed_step`."""
    vessel_values, fleet_values, edge_values, tick_sent = packed_step(writer, vessels, fleet, edge_messages)
    writer.write_packed_step(tick, t, vessel_values, fleet_values, edge_values, tick_sent=tick_sent)


def _write_slowly(path: Path, steps: int, delay: float) -> None:
    from cosim.log.writer import RunLogWriter, finish_on_signals

    with RunLogWriter(**writer_arguments(path)) as log, finish_on_signals(log):
        print("ready", flush=True)
        for tick in range(steps):
            write_step(log, tick, *step(tick))
            print(f"flushed {tick}", flush=True)
            time.sleep(delay)


if __name__ == "__main__":
    _write_slowly(Path(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]))
