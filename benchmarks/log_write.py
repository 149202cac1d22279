"""Run-log encodings side by side: microseconds per step to write and to read back, three vessels,
6000 steps, the paper's record layout, flushed every 10 steps (the scenario default), every file's
chunks compressed alike (`--compression`, default as the run's log: none).

- old: JSON records and JSON Foxglove messages through the pure-Python `mcap` writer (format 1,
  what the log was before the Foxglove SDK);
- JSON through the SDK: the same JSON bytes on the SDK's native MCAP writer, the Foxglove
  transforms as the SDK's typed protobuf message (built from its classes);
- ROS 1 flat through the SDK: `RunLogWriter` as the run uses it (the step's values as the
  recorder hands them over, numpy arrays; every record a row of one array, little-endian
  int64/float64 with a ros1msg schema, every edge's message in one record; the transforms protobuf,
  encoded in C as the SDK encodes it).

Reading: the old file by the `mcap` reader and orjson into arrays, the new one by `load_run`
(one numpy view per channel). Every figure is the best of three in this process.

    python benchmarks/log_write.py [--compression none|lz4|zstd]
"""

from __future__ import annotations

import argparse
import functools
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import foxglove as sdk
import numpy as np
import orjson
from foxglove.channels import FrameTransformsChannel
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from cosim.log.reader import load_run
from cosim.log.writer import COMPRESSIONS, RunLogWriter

STEPS = 6000
FLUSH_EVERY = 10
VESSELS = ("v1", "v2", "v3")
EDGES = (("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2"))
FIELDS = {"x": 1, "y": 1, "psi": 1, "u_r": 1, "v_r": 1, "r": 1, "tau": 3, "z1": 3,
          "gamma": 1, "xi": 1, "zeta": 1, "nu_c_hat": 2, "phi_hat": 4, "V3": 1}
FLEET_FIELDS = {"theta": 2, "V_c": 1}
DT = 0.1
RECORD = sum(FIELDS.values())
OFFSETS = dict(zip(FIELDS, np.cumsum([0, *FIELDS.values()]).tolist()))

Step = tuple[int, float, list[float], list[float], list[float]]
# The pure-Python writer's name for each of the run log's compressions.
OLD_COMPRESSIONS = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}


def packed_steps() -> list[Step]:
    """The steps as flat floats, edges in the log's order."""
    rng = np.random.default_rng(7)
    return [
        (tick, tick * DT, rng.normal(size=len(VESSELS) * RECORD).tolist(), rng.normal(size=3).tolist(),
         rng.normal(size=len(EDGES)).tolist())
        for tick in range(STEPS)
    ]


def writer_arguments() -> dict:
    circle = np.column_stack((np.cos(np.linspace(0, 2 * np.pi, 400)), np.sin(np.linspace(0, 2 * np.pi, 400))))
    return {
        "run_id": "bench", "scenario_name": "bench", "scenario_yaml": "name: bench\n", "seed": 0,
        "vessel_ids": VESSELS, "edges": EDGES, "vessel_fields": FIELDS, "fleet_fields": FLEET_FIELDS,
        "paths": dict.fromkeys(VESSELS, 30.0 * circle), "flush_every": FLUSH_EVERY,
        "norm_fields": [name for name, length in FIELDS.items() if length > 1],
    }


def json_step(tick: int, t: float, vessels: list[float], fleet: list[float], edges: list[float]) -> tuple[list[bytes], list]:
    """Format 1's per-step JSON: a dict per record and edge message, and the /tf message."""
    records = []
    for start in range(0, len(vessels), RECORD):
        message = {"tick": tick, "t": t}
        for name, length in FIELDS.items():
            offset = start + OFFSETS[name]
            message[name] = vessels[offset] if length == 1 else vessels[offset : offset + length]
        records.append(message)
    sec, nsec = divmod(round(t * 1e9), 1_000_000_000)
    transforms = [
        {"timestamp": {"sec": sec, "nsec": nsec}, "parent_frame_id": "world", "child_frame_id": f"vessel_{v}",
         "translation": {"x": r["x"], "y": r["y"], "z": 0.0},
         "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * r["psi"]), "w": math.cos(0.5 * r["psi"])}}
        for v, r in zip(VESSELS, records)
    ]
    payloads = [orjson.dumps(record) for record in records]
    payloads.append(orjson.dumps({"tick": tick, "t": t, "theta": fleet[:2], "V_c": fleet[2]}))
    payloads += [orjson.dumps({"tick": tick, "t": t, "tick_sent": tick, "value": value}) for value in edges]
    return payloads, transforms


def write_old(compression: str, path: Path, steps: list[Step]) -> float:
    start = time.perf_counter()
    with open(path, "wb") as stream:
        writer = Writer(stream, chunk_size=2**62, compression=OLD_COMPRESSIONS[compression])
        writer.start(profile="", library="bench")
        schema = writer.register_schema("record", "jsonschema", b'{"type":"object"}')
        channels = [writer.register_channel(f"/c{k}", "json", schema) for k in range(len(VESSELS) + 1 + len(EDGES))]
        tf = writer.register_channel("/tf", "json", schema)
        for tick, t, vessels, fleet, edges in steps:
            log_time = round(t * 1e9)
            payloads, transforms = json_step(tick, t, vessels, fleet, edges)
            for channel, data in zip(channels, payloads):
                writer.add_message(channel, log_time, data, log_time, tick)
            writer.add_message(tf, log_time, orjson.dumps({"transforms": transforms}), log_time, tick)
            if tick % FLUSH_EVERY == FLUSH_EVERY - 1:
                writer.flush()  # ends the chunk, as format 1's writer did
        writer.finish()
    return time.perf_counter() - start


def sdk_transforms(log_time: int, parent: str, poses: list[tuple[str, float, float, float]]) -> FrameTransforms:
    """Every vessel's frame as the SDK's typed message: three native objects per vessel."""
    sec, nsec = divmod(log_time, 1_000_000_000)
    stamp = Timestamp(sec=sec, nsec=nsec)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child, translation=Vector3(x=x, y=y),
                       rotation=Quaternion(z=math.sin(0.5 * psi), w=math.cos(0.5 * psi)))
        for child, x, y, psi in poses
    ])


def write_json_sdk(compression: str, path: Path, steps: list[Step]) -> float:
    start = time.perf_counter()
    context = sdk.Context()
    options = MCAPWriteOptions(compression=COMPRESSIONS[compression], chunk_size=None, profile="")
    with sdk.open_mcap(path, context=context, writer_options=options) as writer:
        schema = sdk.Schema(name="record", encoding="jsonschema", data=b'{"type":"object"}')
        channels = [sdk.Channel(f"/c{k}", schema=schema, message_encoding="json", context=context).base
                    for k in range(len(VESSELS) + 1 + len(EDGES))]
        tf = FrameTransformsChannel("/tf", context=context)
        for tick, t, vessels, fleet, edges in steps:
            log_time = round(t * 1e9)
            payloads, _ = json_step(tick, t, vessels, fleet, edges)
            for channel, data in zip(channels, payloads):
                channel.log(data, log_time=log_time)
            poses = [(f"vessel_{v}", vessels[o], vessels[o + 1], vessels[o + 2]) for v, o in zip(VESSELS, range(0, len(vessels), RECORD))]
            tf.log(sdk_transforms(log_time, "world", poses), log_time=log_time)
            if tick % FLUSH_EVERY == FLUSH_EVERY - 1:
                writer.flush()
    return time.perf_counter() - start


def write_run_log(compression: str, path: Path, steps: list[Step]) -> float:
    arrays = [(tick, t, np.array(vessels), fleet, np.array(edges)) for tick, t, vessels, fleet, edges in steps]
    start = time.perf_counter()  # the values as the recorder hands them over: arrays
    with RunLogWriter(path, **writer_arguments(), compression=compression) as log:
        for tick, t, vessels, fleet, edges in arrays:
            log.write_packed_step(tick, t, vessels, fleet, edges)
    return time.perf_counter() - start


def read_old(path: Path) -> float:
    start = time.perf_counter()
    columns: dict[str, list] = {}
    with open(path, "rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            if channel.topic != "/tf":
                columns.setdefault(channel.topic, []).append(orjson.loads(message.data))
    arrays = {topic: {name: np.array([m[name] for m in ms]) for name in ms[0]} for topic, ms in columns.items()}
    assert len(arrays["/c0"]["tick"]) == STEPS
    return time.perf_counter() - start


def read_new(path: Path) -> float:
    start = time.perf_counter()
    assert len(load_run(path).ticks) == STEPS
    return time.perf_counter() - start


def best(run: Callable[[Path, list[Step]], float], folder: Path, name: str, steps: list[Step]) -> tuple[float, Path]:
    times = []
    for round_ in range(3):
        path = folder / f"{name}-{round_}.mcap"
        times.append(run(path, steps))
    return min(times), path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compression", choices=list(COMPRESSIONS), default="none", help="of every file's chunks")
    compression = parser.parse_args().compression
    steps = packed_steps()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        old, old_file = best(functools.partial(write_old, compression), folder, "old", steps)
        json_sdk, json_file = best(functools.partial(write_json_sdk, compression), folder, "json-sdk", steps)
        ours, ours_file = best(functools.partial(write_run_log, compression), folder, "ros1", steps)
        read_json = min(read_old(old_file) for _ in range(3))
        read_ours = min(read_new(ours_file) for _ in range(3))
        rows = [
            ("old: JSON, pure-Python mcap writer", old, read_json, old_file.stat().st_size),
            ("JSON through the SDK", json_sdk, read_json, json_file.stat().st_size),
            ("ROS 1 flat through the SDK (RunLogWriter)", ours, read_ours, ours_file.stat().st_size),
        ]
    print(f"{STEPS} steps x {len(VESSELS)} vessels, {len(EDGES)} edges, flushed every {FLUSH_EVERY} steps,"
          f" chunks compressed: {compression}, best of 3")
    print(f"{'encoding':44} {'write us/step':>14} {'read us/step':>13} {'file MB':>8}")
    for name, write, read, size in rows:
        print(f"{name:44} {1e6 * write / STEPS:14.1f} {1e6 * read / STEPS:13.1f} {size / 1e6:8.2f}")
    print(f"write: ROS 1 flat is {old / ours:.1f}x faster than the old path, {json_sdk / ours:.1f}x than JSON through the SDK;"
          f" read: {read_json / read_ours:.1f}x faster than JSON")


if __name__ == "__main__":
    main()
